"""Policy networks: shapes, output range, FNet angle input, torchvision names."""

from __future__ import annotations

import pytest
import torch

from backseat.nets import InceptionNet, InceptionTrunk, PilotNet, build_net, load_inception_weights

torch.set_num_threads(1)

# Names and shapes of torchvision's inception_v3 state_dict (torchvision 0.2x),
# written out here because torchvision cannot be installed beside this torch.
TORCHVISION_SHAPES = {
    "Conv2d_1a_3x3.conv.weight": (32, 3, 3, 3),
    "Conv2d_1a_3x3.bn.running_var": (32,),
    "Conv2d_2a_3x3.conv.weight": (32, 32, 3, 3),
    "Conv2d_2b_3x3.conv.weight": (64, 32, 3, 3),
    "Conv2d_3b_1x1.conv.weight": (80, 64, 1, 1),
    "Conv2d_4a_3x3.conv.weight": (192, 80, 3, 3),
    "Mixed_5b.branch1x1.conv.weight": (64, 192, 1, 1),
    "Mixed_5b.branch5x5_1.conv.weight": (48, 192, 1, 1),
    "Mixed_5b.branch5x5_2.conv.weight": (64, 48, 5, 5),
    "Mixed_5b.branch3x3dbl_1.conv.weight": (64, 192, 1, 1),
    "Mixed_5b.branch3x3dbl_2.conv.weight": (96, 64, 3, 3),
    "Mixed_5b.branch3x3dbl_3.conv.weight": (96, 96, 3, 3),
    "Mixed_5b.branch_pool.conv.weight": (32, 192, 1, 1),
    "Mixed_5c.branch1x1.conv.weight": (64, 256, 1, 1),
    "Mixed_5c.branch_pool.conv.weight": (64, 256, 1, 1),
    "Mixed_5d.branch1x1.conv.weight": (64, 288, 1, 1),
    "Mixed_5d.branch_pool.bn.num_batches_tracked": (),
}


def test_pilotnet_shapes_and_range():
    net = PilotNet()
    x = torch.randint(0, 256, (4, 3, 66, 200), dtype=torch.uint8)
    y = net(x)
    assert y.shape == (4,)
    assert bool((y.abs() < 1).all())
    assert 200_000 < sum(p.numel() for p in net.parameters()) < 400_000


def test_fnet_takes_the_angle():
    net = build_net("pilotnet", fnet=True)
    x = torch.randint(0, 256, (2, 3, 66, 200), dtype=torch.uint8)
    y = net(x, torch.tensor([0.1, -0.2]))
    assert y.shape == (2,)
    assert net.head.fcs[0].in_features == 1152 + 1
    with pytest.raises(ValueError, match="angle"):
        net(x)
    with pytest.raises(ValueError, match="takes no angle"):
        PilotNet()(x, torch.zeros(2))


def test_inception_trunk_names_match_torchvision():
    sd = InceptionTrunk().state_dict()
    for name, shape in TORCHVISION_SHAPES.items():
        assert tuple(sd[name].shape) == shape, name
    assert all(
        k.split(".")[0]
        in {
            "Conv2d_1a_3x3",
            "Conv2d_2a_3x3",
            "Conv2d_2b_3x3",
            "Conv2d_3b_1x1",
            "Conv2d_4a_3x3",
            "Mixed_5b",
            "Mixed_5c",
            "Mixed_5d",
        }
        for k in sd
    )


def test_inception_loads_a_torchvision_state_dict_strictly(tmp_path):
    net = InceptionNet(pool=2, freeze_trunk=True)
    full = {
        k: torch.full_like(v, 0.5) if v.is_floating_point() else v
        for k, v in InceptionTrunk().state_dict().items()
    }
    # keys beyond Mixed_5d, as in a full torchvision file
    full["Mixed_6a.branch3x3.conv.weight"] = torch.zeros(384, 288, 3, 3)
    full["AuxLogits.fc.weight"] = torch.zeros(1000, 768)
    full["fc.weight"] = torch.zeros(1000, 2048)
    path = tmp_path / "inception_v3_google.pth"
    torch.save(full, path)
    load_inception_weights(net, path)
    assert float(net.trunk.Mixed_5d.branch1x1.conv.weight[0, 0, 0, 0]) == 0.5
    del full["Mixed_5c.branch5x5_2.bn.running_mean"]
    with pytest.raises(ValueError, match="lack 1 Inception trunk keys"):
        load_inception_weights(net, full)
    full["Mixed_5c.branch5x5_2.bn.running_mean"] = torch.zeros(7)
    with pytest.raises(RuntimeError, match="size mismatch"):
        load_inception_weights(net, full)


def test_inception_forward_and_freeze():
    net = InceptionNet(pool=1, freeze_trunk=True, fnet=True)
    x = torch.randint(0, 256, (1, 3, 299, 299), dtype=torch.uint8)
    with torch.no_grad():
        feats = net.trunk(x.float())
    assert feats.shape == (1, 288, 35, 35)
    net.train()
    assert not net.trunk.training  # frozen BatchNorm statistics
    net(x, torch.zeros(1)).sum().backward()
    assert all(p.grad is None for p in net.trunk.parameters())
    assert net.head.fcs[0].weight.grad is not None
    assert [fc.out_features for fc in net.head.fcs] == [100, 300, 20]
