"""Tests of semstruct.nn.text_encoder (caption tokenizer and the CLIP stand-in text encoder)."""

import pytest
import torch

from semstruct.nn.text_encoder import SPECIAL_TOKENS, CaptionTokenizer, TextEncoder, split_words

CAPTIONS = ["a red car", "a spotted green chair", "a white mug, front view", "an orange cat, side view"]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_split_words():
    assert split_words("A Red car, front view") == ["a", "red", "car", ",", "front", "view"]
    assert split_words("  ") == []


def test_vocabulary_from_captions():
    tok = CaptionTokenizer.from_captions(CAPTIONS, max_length=8)
    assert tok.vocabulary == tuple(sorted(set(split_words(" ".join(CAPTIONS)))))
    assert tok.vocab_size == len(SPECIAL_TOKENS) + len(tok.vocabulary)
    assert "," in tok.vocabulary and "<pad>" not in tok.vocabulary


def test_encode_layout_empty_prompt_unknown_words_and_truncation():
    tok = CaptionTokenizer(["a", "car", "red"], max_length=6)
    ids = tok.encode(["a red car", "", "a blue car", "a red red red red car"])
    assert ids.dtype == torch.long and ids.shape == (4, 6)
    assert ids[0].tolist() == [1, 4, 6, 5, 2, 0]  # BOS a red car EOS PAD
    assert ids[1].tolist() == [1, 2, 0, 0, 0, 0]  # the unconditional prompt: BOS EOS
    assert ids[2].tolist() == [1, 4, 3, 5, 2, 0]  # "blue" is UNK
    assert ids[3].tolist() == [1, 4, 6, 6, 6, 2]  # cut to L − 2 words, EOS kept


def test_round_trip_and_padding_mask():
    tok = CaptionTokenizer.from_captions(CAPTIONS, max_length=10)
    ids = tok.encode(CAPTIONS)
    assert tok.decode(ids) == CAPTIONS
    mask = tok.padding_mask(ids)
    lengths = [len(split_words(c)) + 2 for c in CAPTIONS]
    assert mask.tolist() == [[j >= n for j in range(10)] for n in lengths]


def test_text_encoder_shapes_and_mask():
    tok = CaptionTokenizer.from_captions(CAPTIONS, max_length=10)
    enc = TextEncoder(tok, dim=16, layers=2, heads=4)
    context, mask = enc.encode(CAPTIONS)
    assert context.shape == (4, 10, 16) and mask.shape == (4, 10) and mask.dtype == torch.bool
    assert torch.equal(mask, tok.padding_mask(tok.encode(CAPTIONS)))
    assert torch.isfinite(context).all()
    empty, empty_mask = enc.encode([""])
    assert torch.isfinite(empty).all() and empty_mask[0].tolist() == [False, False] + [True] * 8


def test_padding_does_not_reach_real_tokens():
    """Key-padding masking: the embedding of PAD cannot change the features of the caption's tokens."""
    torch.manual_seed(0)
    tok = CaptionTokenizer.from_captions(CAPTIONS, max_length=10)
    enc = TextEncoder(tok, dim=16, layers=2, heads=4).eval()
    context, mask = enc.encode(CAPTIONS)
    with torch.no_grad():
        enc.token_embedding.weight[tok.pad_id].normal_()
    changed, _ = enc.encode(CAPTIONS)
    assert torch.allclose(changed[~mask], context[~mask], atol=1e-6)
    assert not torch.allclose(changed[mask], context[mask])


def test_validation_messages():
    with pytest.raises(ValueError, match=r"max_length must be an integer >= 2 \(BOS and EOS\), got 1"):
        CaptionTokenizer(["a"], max_length=1)
    with pytest.raises(ValueError, match="vocabulary entries must be single words"):
        CaptionTokenizer(["a", "red car"])
    with pytest.raises(ValueError, match="vocabulary must not contain duplicates"):
        CaptionTokenizer(["a", "a"])
    tok = CaptionTokenizer(["a"], max_length=4)
    with pytest.raises(ValueError, match="texts must be a list of strings, got str"):
        tok.encode("a")
    with pytest.raises(ValueError, match="dim must be divisible by heads, got dim=10, heads=4"):
        TextEncoder(tok, dim=10, heads=4)
    enc = TextEncoder(tok, dim=8, heads=2)
    with pytest.raises(ValueError, match=r"ids must have shape \(B, 4\), got \(2, 5\)"):
        enc(torch.zeros(2, 5, dtype=torch.long))
    with pytest.raises(ValueError, match=r"ids must lie in \[0, 5\), got \[0, 9\]"):
        enc(torch.tensor([[1, 9, 2, 0]]))
