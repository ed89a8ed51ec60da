"""ReNeg losses: the paper's three properties, the shaping order, behavioral cloning."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from backseat import losses

torch.set_num_threads(1)

# The paper claims properties 1-3 for scalar, inverse and absolute; for the
# exponential loss it notes property 3 fails for fractional D, so only 1 and 2.
CLAIMS = {"scalar": (1, 2, 3), "inverse": (1, 2, 3), "absolute": (1, 2, 3), "exponential": (1, 2)}

dist = st.floats(0.05, 2.0)  # above the floor on D
pos_f = st.floats(0.05, 1.0)
neg_f = st.floats(-1.0, -0.05)


def _grads(name: str, d: float, f: float) -> tuple[float, float, float]:
    """(loss, dLoss/dD, dLoss/df) at theta = 0, prediction = D."""
    pred = torch.tensor([d], dtype=torch.float64, requires_grad=True)
    fb = torch.tensor([f], dtype=torch.float64, requires_grad=True)
    loss = losses.LOSSES[name](pred, torch.zeros(1, dtype=torch.float64), fb).sum()
    gd, gf = torch.autograd.grad(loss, [pred, fb])
    return float(loss.detach()), float(gd), float(gf)


@pytest.mark.parametrize("name", sorted(CLAIMS))
@settings(max_examples=60, deadline=None)
@given(d=dist, fp=pos_f, fn=neg_f)
def test_paper_loss_properties(name, d, fp, fn):
    claims = CLAIMS[name]
    loss_p, gd_p, gf_p = _grads(name, d, fp)
    loss_n, gd_n, gf_n = _grads(name, d, fn)
    if 1 in claims:  # positive examples: minimizing the loss minimizes D
        assert gd_p >= 0
    if 2 in claims:  # negative examples: minimizing the loss maximizes D
        assert gd_n <= 0
    if 3 in claims:  # |loss| grows with |f|: d|L|/df > 0 for f > 0, < 0 for f < 0
        assert gf_p * (1 if loss_p >= 0 else -1) > 0
        assert gf_n * (1 if loss_n >= 0 else -1) < 0


@pytest.mark.parametrize("name", ["exponential", "inverse"])
def test_negative_examples_stay_finite_at_zero_distance(name):
    pred = torch.zeros(3, requires_grad=True)
    loss = losses.LOSSES[name](pred, torch.zeros(3), torch.tensor([-1.0, -0.5, 0.5]))
    assert torch.isfinite(loss).all()
    assert float(loss[0].detach()) == pytest.approx(losses.D_FLOOR**-2)
    loss.sum().backward()
    assert torch.isfinite(pred.grad).all()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=20))
def test_behavioral_cloning_is_mse_on_positive_frames_times_their_share(rows):
    pred, theta, f = (torch.tensor(col, dtype=torch.float64) for col in zip(*rows, strict=True))
    bc = losses.BEHAVIORAL_CLONING
    got = losses.reneg_loss(bc["loss"], pred, theta, f, threshold=bc["threshold"], alpha=bc["alpha"])
    pos = f > 0
    share = pos.double().mean()
    mse = ((pred[pos] - theta[pos]) ** 2).mean() if pos.any() else torch.tensor(0.0)
    assert float(got) == pytest.approx(float(mse * share), abs=1e-9)


def test_scalar_with_unit_feedback_is_mse():
    pred, theta = torch.tensor([0.1, -0.4]), torch.tensor([0.3, 0.2])
    got = losses.reneg_loss("scalar", pred, theta, torch.ones(2))
    assert float(got) == pytest.approx(float(torch.nn.functional.mse_loss(pred, theta)))


def test_shaping_order_threshold_then_alpha():
    f = torch.tensor([0.4, -0.3])
    assert losses.shape_feedback(f, threshold=True, alpha=0.1).tolist() == pytest.approx([1, -0.1])


def test_weighted_and_corrected_losses():
    pred, theta = torch.zeros(2), torch.tensor([0.5, 0.5])
    w = losses.weighted_loss(pred, theta, torch.tensor([1.0, -1.0]), beta=1.0, w_max=2.0)
    assert w.tolist() == pytest.approx([2.0 * 0.25, torch.exp(torch.tensor(-1.0)).item() * 0.25])
    c = losses.corrected_loss(pred, theta, torch.ones(2), correction=torch.tensor([0.2, 0.9]), k=1.0)
    assert c.tolist() == pytest.approx([0.49, 1.0])  # target clipped to 1
    with pytest.raises(ValueError, match="correction"):
        losses.reneg_loss("corrected", pred, theta, torch.ones(2))
    with pytest.raises(ValueError, match="not one of"):
        losses.reneg_loss("huber", pred, theta, torch.ones(2))


def test_fnet_loss_and_cloning_error():
    assert float(losses.fnet_loss(torch.tensor([0.5]), torch.tensor([-0.5]))) == pytest.approx(1.0)
    err = losses.cloning_error_deg(
        torch.tensor([0.1, 0.9]), torch.tensor([0.0, 0.0]), torch.tensor([1.0, -1.0])
    )
    assert float(err) == pytest.approx(5.0)
