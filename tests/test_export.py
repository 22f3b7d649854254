import subprocess
import sys
import textwrap

import pytest
import torch
from torch import Tensor, nn

from tests._torch_threads import _one_thread  # noqa: F401
from tests.problems import damped_responses, small_classifier
from torchreal.nn import MaxNet, RealizationClassifier


@pytest.fixture(scope="module")
def classifier():
    torch.set_num_threads(1)
    return small_classifier()


@pytest.fixture(scope="module")
def responses():
    return damped_responses(8, seed=7)[0]


@pytest.mark.slow  # a fresh interpreter: imports torch again
def test_torchscript_save_and_load_in_a_fresh_process(classifier, responses, tmp_path):
    scripted = torch.jit.script(classifier)
    scripted.save(str(tmp_path / "classifier.pt"))
    torch.save({"x": responses}, tmp_path / "x.pt")
    script = textwrap.dedent(
        f"""
        import torch
        model = torch.jit.load({str(tmp_path / "classifier.pt")!r})
        x = torch.load({str(tmp_path / "x.pt")!r}, weights_only=True)["x"]
        torch.save({{"classes": model(x), "scores": model.scores(x)}}, {str(tmp_path / "out.pt")!r})
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)
    out = torch.load(tmp_path / "out.pt", weights_only=True)
    assert torch.equal(out["classes"], classifier(responses))
    torch.testing.assert_close(out["scores"], classifier.scores(responses), rtol=0, atol=0)
    assert scripted.num_classes == 4


def test_torch_export_round_trip_with_dynamic_batch(classifier, responses, tmp_path):
    batch = torch.export.Dim("batch", min=1, max=1024)
    program = torch.export.export(classifier, (responses,), dynamic_shapes=({0: batch},))
    torch.export.save(program, tmp_path / "classifier.pt2")
    loaded = torch.export.load(tmp_path / "classifier.pt2").module()
    assert torch.equal(loaded(responses), classifier(responses))
    other = damped_responses(3, seed=8)[0]
    assert torch.equal(loaded(other), classifier(other))
    with pytest.raises(RuntimeError, match="finite"):
        loaded(torch.full_like(other, float("nan")))


def test_scripted_outer_module_calls_scores(classifier, responses):
    class Head(nn.Module):
        def __init__(self, realization: RealizationClassifier) -> None:
            super().__init__()
            self.realization = realization
            self.linear = nn.Linear(realization.num_classes, 2)

        def forward(self, x: Tensor) -> Tensor:
            return self.linear(torch.softmax(self.realization.scores(x), dim=-1))

    head = Head(classifier)
    scripted = torch.jit.script(head)
    torch.testing.assert_close(scripted(responses), head(responses))
    scripted(responses).sum().backward()
    assert classifier.similarity.exemplars.grad is not None


@pytest.mark.parametrize("epsilon", [None, 1 / 65])
def test_maxnet_exports_and_scripts_with_the_same_winner(epsilon):
    x = torch.randn(32, 64)
    module = MaxNet(epsilon=epsilon)
    program = torch.export.export(module, (x,))
    assert torch.equal(program.module()(x), x.argmax(-1))
    assert torch.equal(torch.jit.script(module)(x), x.argmax(-1))
    failing = MaxNet(epsilon=0.01, max_iter=1)
    with pytest.raises(RuntimeError, match="did not converge"):
        torch.export.export(failing, (x,)).module()(x)
    with pytest.raises(torch.jit.Error, match="did not converge"):  # TorchScript's wrapper
        torch.jit.script(failing)(x)


@pytest.mark.cuda
def test_cuda_export_and_script(classifier, responses):
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    model = small_classifier().cuda()
    x = responses.cuda()
    expected = model(x)
    assert torch.equal(torch.jit.script(model)(x), expected)
    assert torch.equal(torch.export.export(model, (x,)).module()(x), expected)
    assert torch.equal(expected.cpu(), classifier(responses))
