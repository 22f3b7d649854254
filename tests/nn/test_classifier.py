import pytest
import torch

from tests.problems import WINDOW, damped_responses, small_classifier
from torchreal.features import LogPowerDecay
from torchreal.nn import MaxNet, RealizationClassifier


@pytest.fixture(scope="module")
def classifier():
    torch.set_num_threads(1)
    return small_classifier()


def test_forward_is_label_of_argmax_exemplar_and_classifies(classifier):
    x, y = damped_responses(64, seed=1)
    classes = classifier(x)
    assert classes.shape == (64,) and classes.dtype == torch.int64
    u = classifier.exemplar_similarities(x)
    assert torch.equal(classes, classifier.similarity.exemplar_labels[u.argmax(-1)])
    assert torch.equal(classes, classifier.scores(x).argmax(-1))
    assert classifier.num_classes == 4
    assert (classes == y).float().mean() > 0.9


def test_leading_batch_shape(classifier):
    x, _ = damped_responses(6, seed=2)
    out = classifier(x.reshape(2, 3, -1))
    assert out.shape == (2, 3) and torch.equal(out.flatten(), classifier(x))
    assert classifier.scores(x.reshape(2, 3, -1)).shape == (2, 3, 4)


def test_gradcheck_scores_float64():
    features = LogPowerDecay(dt=0.01, window=0.1, left=2, right=2, num_points=8)
    clf = small_classifier(dtype=torch.float64, features=features, length=60, num_train=80)
    x, _ = damped_responses(2, length=60, dtype=torch.float64, seed=3)
    x.requires_grad_(True)
    assert torch.autograd.gradcheck(clf.scores, (x,))
    # The exemplars receive gradients too (for embedding in a trained model).
    clf.scores(x.detach()).sum().backward()
    assert clf.similarity.exemplars.grad is not None and clf.projection.weight.grad is None


def test_bad_input(classifier):
    with pytest.raises(ValueError, match=r"must have 5000 samples .* received shape \[2, 300\]"):
        classifier(torch.randn(2, 300))
    with pytest.raises(ValueError, match="finite"):
        classifier(torch.full((2, 5000), float("nan")))
    with pytest.raises(ValueError, match=r"must have 5000 samples .* received shape \[\]"):
        classifier(torch.tensor(0.0))
    with pytest.raises(TypeError, match="must have dtype torch.float32.* received torch.float64"):
        classifier(torch.zeros(2, 5000, dtype=torch.float64))
    with pytest.raises(ValueError, match="num_points"):
        RealizationClassifier(
            LogPowerDecay(window=WINDOW, num_points=100),
            classifier.projection,
            classifier.similarity,
            MaxNet(),
        )


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_classifier_and_its_export_match_cpu(classifier):
    import copy

    x, _ = damped_responses(64, seed=3)
    on_gpu = copy.deepcopy(classifier).cuda()
    torch.testing.assert_close(
        on_gpu.scores(x.cuda()).cpu(), classifier.scores(x), rtol=1e-4, atol=1e-4
    )
    assert torch.equal(on_gpu(x.cuda()).cpu(), classifier(x))
    exported = torch.export.export(on_gpu, (x.cuda(),)).module()
    assert torch.equal(exported(x.cuda()).cpu(), classifier(x))
