"""Word-level caption tokenizer and a small Transformer text encoder (the CLIP stand-in of Ch. 4).

Stable Diffusion conditions its UNet on the token features of a frozen CLIP text encoder
(``c`` in Eq. (4.2)); CLIP's weights cannot be fetched here, and the captions of the
procedural objects (:mod:`semstruct.data.synth.objects`) use a vocabulary of a few dozen
words. So :class:`CaptionTokenizer` is word-level, built from the captions themselves,
and :class:`TextEncoder` is a small Transformer trained with the diffusion model
(:func:`semstruct.methods.orientdream.diffusion.train_diffusion`). Both keep CLIP's interface: a fixed
number of token positions ``L`` (77 in CLIP), ``BOS … EOS`` framing with padding after
it, features ``(B, L, D)`` for cross-attention and a key-padding mask. The empty string
encodes to ``BOS EOS``, the unconditional prompt of classifier-free guidance.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["PAD", "BOS", "EOS", "UNK", "SPECIAL_TOKENS", "CaptionTokenizer", "TextEncoder", "split_words"]

PAD, BOS, EOS, UNK = "<pad>", "<bos>", "<eos>", "<unk>"
SPECIAL_TOKENS = (PAD, BOS, EOS, UNK)
"""Ids 0 … 3, in this order; words follow from id 4."""

# Lower-case words (letters, digits, inner apostrophes) and single punctuation marks.
_WORD = re.compile(r"[a-z0-9]+(?:'[a-z0-9]+)*|[^\sa-z0-9]")


def split_words(text: str) -> list[str]:
    """Lower-cased words and punctuation marks of ``text``.

    ``"A red car, front view"`` → ``["a", "red", "car", ",", "front", "view"]``.
    """
    return _WORD.findall(text.lower())


class CaptionTokenizer:
    """Fixed-length word-level tokenizer.

    Parameters
    ----------
    vocabulary : sequence of str
        The words (as :func:`split_words` gives them), ids from 4 in this order; special
        tokens and duplicates are not allowed.
    max_length : int
        ``L``, token positions of every encoded caption, ``BOS`` and ``EOS`` included
        (``≥ 2``). Longer captions are cut to their first ``L − 2`` words.

    Words outside the vocabulary encode to ``UNK``. Build one from training captions with
    :meth:`from_captions`; include every caption variant the model will see (e.g. the
    view suffixes of :func:`~semstruct.methods.orientdream.orientation_encoding.view_suffix`).
    """

    pad_id, bos_id, eos_id, unk_id = 0, 1, 2, 3

    def __init__(self, vocabulary: Sequence[str], max_length: int = 16) -> None:
        if isinstance(max_length, bool) or int(max_length) != max_length or max_length < 2:
            raise ValueError(f"max_length must be an integer >= 2 (BOS and EOS), got {max_length!r}")
        words = list(vocabulary)
        bad = [w for w in words if not isinstance(w, str) or w in SPECIAL_TOKENS or split_words(w) != [w]]
        if bad:
            raise ValueError(f"vocabulary entries must be single words as split_words gives them, not special tokens; got {bad[:5]}")
        if len(set(words)) != len(words):
            raise ValueError("vocabulary must not contain duplicates")
        self.max_length = int(max_length)
        self.vocabulary = tuple(words)
        self._ids = {w: i for i, w in enumerate(SPECIAL_TOKENS + self.vocabulary)}

    @classmethod
    def from_captions(cls, captions: Sequence[str], max_length: int = 16) -> "CaptionTokenizer":
        """Tokenizer whose vocabulary is every word of ``captions``, sorted."""
        return cls(sorted({w for c in captions for w in split_words(c)}), max_length)

    @property
    def vocab_size(self) -> int:
        """Number of ids, special tokens included."""
        return len(SPECIAL_TOKENS) + len(self.vocabulary)

    def encode(self, texts: Sequence[str]) -> torch.Tensor:
        """Token ids ``(B, L)`` int64 of ``B`` texts: ``BOS w_1 … w_n EOS PAD …``."""
        if isinstance(texts, str) or not all(isinstance(t, str) for t in texts):
            raise ValueError(f"texts must be a list of strings, got {type(texts).__name__}")
        ids = torch.full((len(texts), self.max_length), self.pad_id, dtype=torch.long)
        for row, text in enumerate(texts):
            words = split_words(text)[: self.max_length - 2]
            tokens = [self.bos_id, *(self._ids.get(w, self.unk_id) for w in words), self.eos_id]
            ids[row, : len(tokens)] = torch.tensor(tokens)
        return ids

    def decode(self, ids: torch.Tensor) -> list[str]:
        """Texts of token ids ``(B, L)``: words up to ``EOS``, punctuation attached to the word before it."""
        if ids.ndim != 2:
            raise ValueError(f"ids must have shape (B, L), got {tuple(ids.shape)}")
        words = SPECIAL_TOKENS + self.vocabulary
        out = []
        for row in ids.tolist():
            text = ""
            for i in row:
                if i == self.eos_id:
                    break
                if i in (self.pad_id, self.bos_id):
                    continue
                w = words[i]
                text += w if not text or not w[0].isalnum() else " " + w
            out.append(text)
        return out

    def padding_mask(self, ids: torch.Tensor) -> torch.Tensor:
        """Key-padding mask ``(B, L)`` bool of token ids, True at ``PAD`` (positions attention ignores)."""
        return ids == self.pad_id


class TextEncoder(nn.Module):
    """Token and position embeddings, a pre-norm ``nn.TransformerEncoder`` and a final LayerNorm (CLIP text tower layout).

    Parameters
    ----------
    tokenizer : CaptionTokenizer
        Fixes the vocabulary size and ``L``; kept as ``self.tokenizer`` for :meth:`encode`.
    dim : int
        ``D``, the width of the context it outputs (the UNet's ``context_dim``).
    layers, heads : int
    dropout : float

    Attention is bidirectional and ignores padding; the outputs at padded positions are
    defined but carry no information, and the mask tells cross-attention to skip them.

    Shapes: ``forward(ids (B, L))`` → ``context (B, L, D)``, ``key_padding_mask (B, L)``.
    """

    def __init__(self, tokenizer: CaptionTokenizer, dim: int = 64, layers: int = 2, heads: int = 4, dropout: float = 0.0) -> None:
        super().__init__()
        for name, value in (("dim", dim), ("layers", layers), ("heads", heads)):
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if dim % heads:
            raise ValueError(f"dim must be divisible by heads, got dim={dim}, heads={heads}")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout!r}")
        self.tokenizer = tokenizer
        self.dim = int(dim)
        self.token_embedding = nn.Embedding(tokenizer.vocab_size, self.dim, padding_idx=tokenizer.pad_id)
        self.position_embedding = nn.Parameter(torch.randn(tokenizer.max_length, self.dim) * 0.01)
        layer = nn.TransformerEncoderLayer(
            self.dim, heads, 2 * self.dim, dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.final_norm = nn.LayerNorm(self.dim)

    def forward(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if ids.ndim != 2 or ids.shape[1] != self.tokenizer.max_length:
            raise ValueError(f"ids must have shape (B, {self.tokenizer.max_length}), got {tuple(ids.shape)}")
        if ids.numel() and (int(ids.min()) < 0 or int(ids.max()) >= self.tokenizer.vocab_size):
            raise ValueError(f"ids must lie in [0, {self.tokenizer.vocab_size}), got [{int(ids.min())}, {int(ids.max())}]")
        mask = self.tokenizer.padding_mask(ids)
        h = self.token_embedding(ids) + self.position_embedding
        return self.final_norm(self.encoder(h, src_key_padding_mask=mask)), mask

    def encode(self, texts: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`forward` of ``tokenizer.encode(texts)``, on this module's device."""
        return self(self.tokenizer.encode(texts).to(self.position_embedding.device))
