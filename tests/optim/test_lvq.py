import numpy as np
import pytest
import torch

from torchreal.optim import LVQ


def hand_written_lvq(q, labels, batches, lrs, attract_epochs):
    """Eqs. 12-14 per sample, in NumPy; ``batches`` is a list of epochs of (features, targets)."""
    q = q.copy()
    for epoch, (epoch_batches, epoch_lrs) in enumerate(zip(batches, lrs, strict=True)):
        for (x, t), lr in zip(epoch_batches, epoch_lrs, strict=True):
            lr = q.dtype.type(lr)
            for y, c in zip(x, t, strict=True):
                d = ((q - y) ** 2).sum(axis=1)
                s = int(np.argmin(d))
                if labels[s] == c:
                    if epoch < attract_epochs:
                        q[s] = q[s] + lr * (y - q[s])
                    continue
                r = int(np.argmin(np.where(labels == c, d, np.inf)))
                q[s] = q[s] - lr * (y - q[s])
                q[r] = q[r] + lr * (y - q[r])
    return q


def batch_reference(q, labels, x, t, lr, attract):
    """The vectorised semantics written as a loop: mean signed difference per exemplar."""
    q0 = q.copy()
    d = ((q0[None] - x[:, None]) ** 2).sum(-1)
    moves = [[] for _ in range(len(q0))]
    for i, c in enumerate(t):
        s = int(np.argmin(d[i]))
        if labels[s] == c:
            if attract:  # after the attraction epochs a correct sample moves nothing
                moves[s].append(x[i] - q0[s])
            continue
        r = int(np.argmin(np.where(labels == c, d[i], np.inf)))
        moves[s].append(-(x[i] - q0[s]))
        moves[r].append(x[i] - q0[r])
    out = q0.copy()
    for j, m in enumerate(moves):
        if m:
            out[j] = q0[j] + lr * np.mean(m, axis=0)
    return out


def problem(dtype, n_per_class=30, seed=0, spread=0.8):
    g = torch.Generator().manual_seed(seed)
    centres = torch.tensor([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]], dtype=dtype)
    y = torch.arange(3).repeat(n_per_class)
    x = centres[y] + spread * torch.randn(len(y), 2, generator=g, dtype=dtype)
    q = centres.repeat_interleave(2, 0) + 0.3 * torch.randn(6, 2, generator=g, dtype=dtype)
    return x, y, q, torch.arange(3).repeat_interleave(2)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_sequential_equals_hand_written_loop_bit_for_bit_under_a_scheduler(dtype):
    x, y, q0, labels = problem(dtype)
    q = torch.nn.Parameter(q0.clone())
    opt = LVQ([q], labels, lr=0.2, attract_epochs=2)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda k: 1.0 / (1 + k))
    batches, lrs = [], []
    for _ in range(4):
        epoch_batches, epoch_lrs = [], []
        for start in range(0, len(y), 25):
            xb, yb = x[start : start + 25], y[start : start + 25]
            epoch_lrs.append(opt.param_groups[0]["lr"])
            opt.step(xb, yb)
            sched.step()
            epoch_batches.append((xb.numpy(), yb.numpy()))
        batches.append(epoch_batches)
        lrs.append(epoch_lrs)
        opt.end_epoch()
    assert len({lr for epoch in lrs for lr in epoch}) > 10  # the scheduler really drove it
    expected = hand_written_lvq(q0.numpy(), labels.numpy(), batches, lrs, attract_epochs=2)
    assert np.array_equal(q.detach().numpy(), expected)
    assert opt.epoch == 4


@pytest.mark.parametrize("attract", [True, False])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_vectorized_matches_its_loop_definition(attract, dtype):
    x, y, q0, labels = problem(dtype, seed=1)
    q = torch.nn.Parameter(q0.clone())
    opt = LVQ([q], labels, lr=0.3, attract_epochs=1 if attract else 0, mode="vectorized")
    errors = opt.step(x, y)
    expected = batch_reference(q0.numpy(), labels.numpy(), x.numpy(), y.numpy(), 0.3, attract)
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    np.testing.assert_allclose(q.detach().numpy(), expected, rtol=tol, atol=tol)
    d = torch.cdist(x, q0)
    assert int(errors) == int((labels[d.argmin(1)] != y).sum()) > 0


def test_vectorized_with_batch_size_one_is_sequential():
    x, y, q0, labels = problem(torch.float64, seed=2)
    qa, qb = torch.nn.Parameter(q0.clone()), torch.nn.Parameter(q0.clone())
    a = LVQ([qa], labels, lr=0.1, attract_epochs=1)
    b = LVQ([qb], labels, lr=0.1, attract_epochs=1, mode="vectorized")
    for i in range(len(y)):
        a.step(x[i : i + 1], y[i : i + 1])
        b.step(x[i : i + 1], y[i : i + 1])
    torch.testing.assert_close(qa, qb, rtol=1e-12, atol=1e-12)


def test_attraction_stops_after_attract_epochs_and_zero_lr_freezes():
    x, y, q0, labels = problem(torch.float64, seed=3)
    q = torch.nn.Parameter(q0.clone())
    opt = LVQ([q], labels, lr=0.1, attract_epochs=1)
    correct = labels[torch.cdist(x, q0).argmin(1)] == y
    opt.end_epoch()  # past the attraction epochs: correctly classified samples change nothing
    opt.step(x[correct], y[correct])
    assert torch.equal(q.detach(), q0)
    opt.param_groups[0]["lr"] = 0.0
    opt.step(x, y)
    assert torch.equal(q.detach(), q0)


@pytest.mark.parametrize("mode", ["sequential", "vectorized"])
def test_training_reaches_high_accuracy_and_state_round_trips(mode):
    x, y, q0, labels = problem(torch.float32, n_per_class=60, seed=4, spread=0.4)
    q = torch.nn.Parameter(q0.clone())
    opt = LVQ([q], labels, lr=0.1, attract_epochs=3, mode=mode)
    sched = torch.optim.lr_scheduler.LinearLR(opt, 1.0, 0.0, total_iters=15)
    for _ in range(15):
        opt.step(x, y)
        opt.end_epoch()
        sched.step()
    accuracy = (labels[torch.cdist(x, q.detach()).argmin(1)] == y).float().mean()
    assert accuracy > 0.95
    clone = LVQ([torch.nn.Parameter(q.detach().clone())], labels)
    clone.load_state_dict(opt.state_dict())
    assert clone.epoch == 15 and clone.param_groups[0]["mode"] == mode


def test_bad_input():
    x, y, q0, labels = problem(torch.float32)
    q = torch.nn.Parameter(q0.clone())
    with pytest.raises(ValueError, match="exactly one exemplar tensor"):
        LVQ([q, torch.nn.Parameter(q0.clone())], labels)
    with pytest.raises(ValueError, match=r"exemplar_labels must have shape \(n,\) = \(6,\)"):
        LVQ([q], labels[:-1])
    with pytest.raises(ValueError, match="mode"):
        LVQ([q], labels, mode="batch")
    with pytest.raises(ValueError, match="lr"):
        LVQ([q], labels, lr=1.5)
    opt = LVQ([q], labels)
    with pytest.raises(ValueError, match=r"features must have shape \(B, 2\)"):
        opt.step(x[:, :1], y)
    with pytest.raises(ValueError, match="class with an exemplar"):
        opt.step(x, y + 1)
    with pytest.raises(TypeError, match="dtype"):
        opt.step(x.double(), y)
    with pytest.raises(ValueError, match="finite"):
        opt.step(x.index_fill(0, torch.tensor([0]), float("nan")), y)
    with pytest.raises(ValueError, match="targets"):
        opt.step(x, y[:-1])


@pytest.mark.cuda
def test_cuda_sequential_matches_cpu():
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    x, y, q0, labels = problem(torch.float64)
    qc, qg = torch.nn.Parameter(q0.clone()), torch.nn.Parameter(q0.cuda())
    LVQ([qc], labels, lr=0.1).step(x, y)
    LVQ([qg], labels.cuda(), lr=0.1, mode="sequential").step(x.cuda(), y.cuda())
    torch.testing.assert_close(qg.detach().cpu(), qc.detach(), rtol=1e-12, atol=1e-12)
