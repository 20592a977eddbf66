import numpy as np
import pytest
from scipy.spatial.distance import cdist

from semstruct.methods.wireframes.properties import PROPERTIES, PropertySettings, check_properties, dissimilarity, pass_rates
from semstruct.metrics.wireframe import MetricSpec, standard_metrics


def _vertex_hausdorff(p, g):
    """Hausdorff distance between vertex sets: a true metric on finite sets."""
    d = cdist(p.vertices, g.vertices)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _directed_mean(p, g):
    """Mean distance from predicted to GT vertices: asymmetric, blind to extra GT parts."""
    return float(cdist(p.vertices, g.vertices).min(axis=1).mean())

#: The smoothness path these tests were sized with: 10 increments of 5 cm.
SIZED = PropertySettings(smoothness_steps=10, smoothness_step=0.05)

FAKES = {
    "vertex_hausdorff": MetricSpec("vertex_hausdorff", _vertex_hausdorff, False, "true metric"),
    "directed_mean": MetricSpec("directed_mean", _directed_mean, False, "asymmetric"),
    "constant": MetricSpec("constant", lambda p, g: 0.5, True, "ignores its inputs"),
}


@pytest.fixture(scope="module")
def fake_rates():
    return pass_rates(check_properties(FAKES, np.random.default_rng(0), 4, SIZED, progress=False))


def test_table_has_every_property_for_every_metric(fake_rates):
    assert list(fake_rates.columns) == list(PROPERTIES)
    assert set(fake_rates.index) == set(FAKES)


def test_a_true_metric_passes_the_metric_axioms(fake_rates):
    row = fake_rates.loc["vertex_hausdorff"]
    for prop in ("identity_of_indiscernibles", "symmetry", "near_symmetry", "triangle_inequality_randother",
                 "triangle_inequality_add_noise", "triangle_inequality_del1_del2"):
        assert row[prop] == 1.0, prop


def test_an_asymmetric_score_fails_symmetry(fake_rates):
    assert fake_rates.loc["directed_mean", "symmetry"] < 1.0


def test_a_score_that_ignores_its_input_fails_identity_and_smoothness(fake_rates):
    row = fake_rates.loc["constant"]
    assert row["identity_of_indiscernibles"] == 0.0  # 1 - 0.5 != 0
    assert row["smoothness"] == 0.0  # it never reacts
    assert row["monotonic_when_deleting_edges"] == 1.0  # constant is (weakly) monotone


def test_dissimilarity_orients_scores():
    spec_hi = MetricSpec("s", lambda p, g: 0.8, True, "")
    spec_lo = MetricSpec("d", lambda p, g: 0.8, False, "")
    assert dissimilarity(spec_hi, None, None) == pytest.approx(0.2)
    assert dissimilarity(spec_lo, None, None) == 0.8


def test_our_metrics_have_the_properties_they_are_meant_to_have():
    metrics = standard_metrics(spacing=0.5)
    chosen = {k: metrics[k] for k in ("edge_iou", "hausdorff", "edge_f1", "corner_f1")}
    rates = pass_rates(check_properties(chosen, np.random.default_rng(1), 3, SIZED, progress=False))
    for name in chosen:
        assert rates.loc[name, "identity_of_indiscernibles"] == 1.0, name
        assert rates.loc[name, "symmetry"] == 1.0, name
        assert rates.loc[name, "monotonic_when_deleting_edges"] == 1.0, name
        assert rates.loc[name, "monotonic_when_adding_wrong_edges"] == 1.0, name
    # the cylinder IoU reacts smoothly to a moving vertex; a thresholded F1 jumps once or not at all
    assert rates.loc["edge_iou", "smoothness"] == 1.0
    assert rates.loc["corner_f1", "smoothness"] == 0.0
