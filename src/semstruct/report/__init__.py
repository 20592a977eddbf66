"""Claims ledger, metrics files and reports/README.md."""
