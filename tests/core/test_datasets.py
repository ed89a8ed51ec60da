"""Datasets: subsampling, flips, the split, preprocessing, labels on disk."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from backseat.datasets import (
    DatasetError,
    FeedbackDataset,
    Preprocess,
    read_labels,
    split_indices,
    subsample_indices,
)
from backseat.drive import Drive

torch.set_num_threads(1)


def make_drive(n=40, fps=20.0, h=24, w=32, seed=0, frames=True):
    rng = np.random.default_rng(seed)
    return Drive(
        theta=rng.uniform(-1, 1, n),
        t=np.arange(n) / fps,
        speed=np.full(n, 5.0),
        pose=np.zeros((n, 3)),
        frames=rng.integers(0, 256, (n, h, w, 3), dtype=np.uint8) if frames else None,
    )


def test_subsample_to_about_two_fps():
    t = np.arange(200) / 20.0  # 10 s at 20 fps
    idx = subsample_indices(t, 2.0)
    assert len(idx) == 20
    np.testing.assert_array_equal(idx[:3], [0, 10, 20])
    assert len(subsample_indices(t, None)) == 200


def test_block_split_keeps_contiguous_blocks_apart():
    ids = np.repeat([0, 1], [100, 60])
    tr, va = split_indices(ids, val_frac=0.15, block_len=10, seed=3)
    assert len(np.intersect1d(tr, va)) == 0 and len(tr) + len(va) == 160
    assert 0.1 <= len(va) / 160 <= 0.25
    blocks_val = {(ids[i], (i - (0 if ids[i] == 0 else 100)) // 10) for i in va}
    blocks_tr = {(ids[i], (i - (0 if ids[i] == 0 else 100)) // 10) for i in tr}
    assert not blocks_val & blocks_tr  # no block straddles the split
    tr2, va2 = split_indices(ids, how="random", seed=3)
    assert len(va2) == 24


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 12), st.integers(0, 1000))
def test_flip_augmentation_mirrors_image_and_steering_keeps_feedback(n, seed):
    rng = np.random.default_rng(seed)
    images = torch.from_numpy(rng.integers(0, 256, (n, 3, 4, 5), dtype=np.uint8))
    theta, f, c = (rng.uniform(-1, 1, n).astype(np.float32) for _ in range(3))
    ds = FeedbackDataset(images, theta, f, correction=c)
    assert len(ds) == 2 * n
    idx = torch.arange(n)
    plain, flipped = ds.batch(idx), ds.batch(idx + n)
    assert torch.equal(flipped["image"], plain["image"].flip(-1))
    assert torch.equal(flipped["theta"], -plain["theta"])
    assert torch.equal(flipped["correction"], -plain["correction"])
    assert torch.equal(flipped["f"], plain["f"])
    assert torch.equal(ds.images, images)  # batches never modify the stored frames


def test_batches_depend_only_on_seed_and_epoch_and_resume_mid_epoch():
    ds = FeedbackDataset(torch.zeros(10, 3, 2, 2, dtype=torch.uint8), np.linspace(-1, 1, 10), np.ones(10))
    a = [b["theta"] for b in ds.batches(4, seed=1, epoch=2)]
    b = [b["theta"] for b in ds.batches(4, seed=1, epoch=2, start=2)]
    assert len(a) == 5 and all(torch.equal(x, y) for x, y in zip(a[2:], b, strict=True))
    c = [b["theta"] for b in ds.batches(4, seed=1, epoch=3)]
    assert not all(torch.equal(x, y) for x, y in zip(a, c, strict=True))


def test_preprocess_crops_and_resizes():
    frames = np.zeros((2, 120, 160, 3), np.uint8)
    frames[:, :60] = 255  # bright sky, cropped away
    out = Preprocess(66, 200, crop_top=0.5)(frames)
    assert out.shape == (2, 3, 66, 200) and out.dtype == np.uint8
    assert out.max() == 0
    with pytest.raises(DatasetError, match="expected uint8"):
        Preprocess(66, 200)(frames.astype(np.float32))


def test_from_drives_subsamples_masks_and_checks_shapes():
    d1, d2 = make_drive(40, seed=1), make_drive(20, seed=2)
    mask = np.ones(40, bool)
    mask[10] = False
    ds = FeedbackDataset.from_drives(
        [d1, d2],
        [np.ones(40), np.zeros(20)],
        corrections_deg=[np.full(40, 5.0), np.zeros(20)],
        preprocess=Preprocess(8, 10),
        fps=2.0,
        masks=[mask, np.ones(20, bool)],
    )
    assert ds.n_frames == 3 + 2  # frames 0, 20, 30 of d1 (10 is unlabeled); 0, 10 of d2
    assert ds.images.shape == (5, 3, 8, 10)
    np.testing.assert_allclose(ds.correction[:3].numpy(), 0.1)  # 5 deg / 50
    assert ds.drive_id.tolist() == [0, 0, 0, 1, 1]
    with pytest.raises(DatasetError, match="drive 1: feedback has shape"):
        FeedbackDataset.from_drives([d1, d2], [np.ones(40), np.ones(3)])
    with pytest.raises(DatasetError, match="has no frames"):
        FeedbackDataset.from_drives([make_drive(frames=False)], [np.ones(40)])
    with pytest.raises(DatasetError, match="row 1: field 'f'"):
        FeedbackDataset(torch.zeros(2, 3, 2, 2, dtype=torch.uint8), [0, 0], [0, np.nan])


def test_read_labels_aggregates_annotators(tmp_path):
    (tmp_path / "labels.csv").write_text("\ufeffframe,correction_deg,annotator\n0,4,a\n0,8,b\n2,-3,a\n,,\n")
    c, mask = read_labels(tmp_path, 4)
    np.testing.assert_allclose(c, [6.0, 0.0, -3.0, 0.0])
    assert mask.tolist() == [True, False, True, False]
    (tmp_path / "labels.csv").write_text("frame,correction_deg\n0,4\n1,left\n")
    with pytest.raises(DatasetError, match="line 3, field 'correction_deg': 'left'"):
        read_labels(tmp_path, 4)
    (tmp_path / "labels.csv").write_text("frame,correction_deg\n9,4\n")
    with pytest.raises(DatasetError, match="line 2, field 'frame': 9 is not in"):
        read_labels(tmp_path, 4)


def test_a_disk_cached_dataset_trains_on_the_same_batches_without_loading_into_memory(tmp_path):
    drives = [make_drive(80, seed=s) for s in range(3)]
    fb = [np.linspace(-1, 1, 80)] * 3
    pre = Preprocess(8, 10)
    in_ram = FeedbackDataset.from_drives(drives, fb, preprocess=pre, fps=None)
    cached = FeedbackDataset.from_drives(drives, fb, preprocess=pre, fps=None, cache=tmp_path / "images.npy")
    assert cached.on_disk and not in_ram.on_disk
    assert isinstance(cached.images.numpy().base, np.memmap) or (tmp_path / "images.npy").stat().st_size > 0
    for (tr_a, va_a), (tr_b, va_b) in [(in_ram.split(seed=1), cached.split(seed=1))]:
        assert tr_b.images.data_ptr() == cached.images.data_ptr()  # the split shares the file
        for a, b in zip(tr_a.batches(16, seed=3, epoch=1), tr_b.batches(16, seed=3, epoch=1), strict=True):
            for key in ("image", "theta", "f", "correction"):
                assert torch.equal(a[key], b[key]), key
        assert torch.equal(
            va_a.batch(torch.arange(va_a.n_frames))["image"], va_b.batch(torch.arange(va_b.n_frames))["image"]
        )


def test_a_frame_cache_is_built_once_and_reused_without_decoding(tmp_path):
    """The worker names a snapshot's cache after the snapshot: a second job maps it instead of
    decoding frames again (shown here by offering other frames: the cached ones come back)."""
    from backseat.datasets import Preprocess

    pre = Preprocess(12, 16)
    cache = tmp_path / "snap.npy"
    first = FeedbackDataset.from_drives([make_drive(seed=1)], [np.ones(40)], preprocess=pre, cache=cache)
    other = make_drive(seed=2)
    again = FeedbackDataset.from_drives([other], [np.ones(40)], preprocess=pre, cache=cache)
    assert again.on_disk and torch.equal(again.images, first.images)
    fresh = FeedbackDataset.from_drives([other], [np.ones(40)], preprocess=pre)
    assert not torch.equal(fresh.images, first.images)
    # a cache of another shape (other sampling) is rebuilt, never misread
    rebuilt = FeedbackDataset.from_drives([other], [np.ones(40)], preprocess=pre, fps=None, cache=cache)
    assert rebuilt.n_frames == 40 and not list(tmp_path.glob("*.tmp"))
