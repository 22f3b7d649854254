"""Speed of the classifier stages against their natural baselines, all measured in one run.

    python benchmarks/classifier.py [--threads 1] [--batch 256] [--repeats 15] [--device cuda]

Three tables, medians over ``--repeats`` runs after a warm-up, each ratio against the first row of
its table:

1. whole classifier on (B, 5000) responses (eager, TorchScript, torch.export) against one
   elementwise pass over the same input and against addmm + argmax on the projected features;
2. maxnet (adaptive and the paper's plain epsilon = 1/65 form) against argmax, with iterations;
3. one LVQ epoch (sequential, vectorised) against a hand-written per-sample loop, and
   scikit-learn's NearestCentroid and LDA (eigen) fits on the same features.

With ``--device cuda`` the classifier, its exports and the LVQ epochs run on the GPU (each timing
synchronised); the classifier is fit on the CPU first, as the training job does, and
scikit-learn's fits stay on the CPU.
"""

import argparse
import math
import statistics
import time

import torch

from torchreal.features import LogPowerDecay
from torchreal.nn import FisherProjection, fit_classifier, maxnet
from torchreal.optim import LVQ

WINDOW = 1.36  # s, the feature window of the 1.47 Hz responses below: two periods

SYNC = [lambda: None]  # torch.cuda.synchronize on a GPU: a kernel launch is not its run


def median_seconds(fn, repeats):
    fn()
    SYNC[0]()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        SYNC[0]()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def responses(batch, num_classes, seed=0):
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(5000, dtype=torch.float64) * 0.01
    labels = torch.arange(batch) % num_classes
    rate = 0.03 * (labels[:, None] + 1) * (1 + 0.05 * torch.randn(batch, 1, generator=g))
    phase = 2 * math.pi * torch.rand(batch, 1, generator=g)
    a = 0.005 * torch.exp(-rate * t) * torch.sin(2 * math.pi * 1.47 * t + phase)
    a = a + 2e-5 * torch.randn(batch, 5000, generator=g, dtype=torch.float64)
    return a.float(), labels


def print_table(title, rows):
    print(f"\n{title}")
    base = rows[0][1]
    width = max(len(name) for name, *_ in rows)
    print(f"  {'':{width}}  {'median':>11}  {'vs first':>9}  note")
    for name, seconds, note in rows:
        print(f"  {name:{width}}  {seconds * 1e3:8.3f} ms  {seconds / base:8.2f}x  {note}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            parser.error("--device cuda: no CUDA device is visible to torch")
        SYNC[0] = torch.cuda.synchronize
        where = torch.cuda.get_device_name(device)
    else:
        where = "CPU"
    num_classes, per_class, b, r = 8, 4, args.batch, args.repeats
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), float32, {where}")

    # Fit a classifier on 800 training responses.
    x_train, y_train = responses(800, num_classes)
    clf = fit_classifier(
        x_train,
        y_train,
        exemplars_per_class=per_class,
        shrinkage=1e-3,
        features=LogPowerDecay(window=WINDOW),
        generator=torch.Generator().manual_seed(0),
    ).eval()
    clf = clf.to(device)
    x_train, y_train = x_train.to(device), y_train.to(device)
    features, similarity = clf.features, clf.similarity
    with torch.no_grad():
        f_train = features(x_train)
        z_train = clf.projection(f_train)
    q, ql = similarity.exemplars.detach().clone(), similarity.exemplar_labels  # initial
    opt = LVQ([similarity.exemplars], ql, lr=0.05, attract_epochs=1, mode="vectorized")
    for _ in range(5):
        opt.step(z_train, y_train)
        opt.end_epoch()
    x, y = (t.to(device) for t in responses(b, num_classes, seed=1))
    with torch.no_grad():
        accuracy = float((clf(x) == y).float().mean())
        scripted = torch.jit.script(clf)
        exported = torch.export.export(clf, (x,)).module()
        z = clf.embed(x)
        bias = -0.5 * (similarity.exemplars * similarity.exemplars).sum(1)
        qt = similarity.exemplars.T.contiguous()
        out = torch.empty_like(x)
        rows = [
            ("one elementwise pass (x*x)", median_seconds(lambda: torch.mul(x, x, out=out), r), ""),
            (
                "addmm + argmax on features",
                median_seconds(lambda: torch.addmm(bias, z, qt).argmax(-1), r),
                f"(B, {z.shape[1]}) x ({z.shape[1]}, {qt.shape[1]})",
            ),
            ("log-power features only", median_seconds(lambda: features(x), r), ""),
            ("classifier, eager", median_seconds(lambda: clf(x), r), f"accuracy {accuracy:.3f}"),
            ("classifier, TorchScript", median_seconds(lambda: scripted(x), r), ""),
            ("classifier, torch.export", median_seconds(lambda: exported(x), r), ""),
            ("classifier.scores, eager", median_seconds(lambda: clf.scores(x), r), ""),
        ]
    eager = rows[3][1]
    print_table(
        f"1. classifier on ({b}, 5000) responses, {num_classes} classes x {per_class} exemplars: "
        f"{b / eager:,.0f} responses/s eager",
        rows,
    )

    # Maxnet against argmax on 64 scores per row.
    n = 64
    for batch in (1, 1024):
        mrows = []
        s = torch.randn(batch, n, generator=torch.Generator().manual_seed(batch)).to(device)
        fast, plain = maxnet(s), maxnet(s, epsilon=1 / (n + 1))
        same = torch.equal(fast.winners, s.argmax(-1)) and torch.equal(plain.winners, s.argmax(-1))
        mrows += [
            ("argmax", median_seconds(lambda s=s: s.argmax(-1), r), ""),
            (
                "maxnet, adaptive 1/k",
                median_seconds(lambda s=s: maxnet(s), r),
                f"iterations mean {fast.iterations.float().mean():.1f}, max "
                f"{int(fast.iterations.max())}; winners == argmax: {same}",
            ),
            (
                "maxnet, plain eps=1/65",
                median_seconds(lambda s=s: maxnet(s, epsilon=1 / (n + 1)), max(3, r // 3)),
                f"iterations mean {plain.iterations.float().mean():.1f}, max "
                f"{int(plain.iterations.max())}",
            ),
        ]
        print_table(f"2. maxnet on ({batch}, {n}) Gaussian scores", mrows)

    # One LVQ epoch on the projected training features.
    import numpy as np
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
    from sklearn.neighbors import NearestCentroid

    zn, yn = z_train.detach(), y_train

    def hand_loop():
        qq, labels = q.clone(), ql.tolist()
        for yv, c in zip(zn, yn.tolist(), strict=True):
            d = ((qq - yv) ** 2).sum(dim=1)
            s = int(torch.argmin(d))
            if labels[s] == c:
                qq[s] = qq[s] + 0.05 * (yv - qq[s])
                continue
            rr = int(torch.argmin(torch.where(ql == c, d, torch.full_like(d, float("inf")))))
            qq[s] = qq[s] - 0.05 * (yv - qq[s])
            qq[rr] = qq[rr] + 0.05 * (yv - qq[rr])

    def lvq_epoch(mode, batch_size):
        p = torch.nn.Parameter(q.clone())
        o = LVQ([p], ql, lr=0.05, attract_epochs=1, mode=mode)
        for start in range(0, len(yn), batch_size):
            o.step(zn[start : start + batch_size], yn[start : start + batch_size])

    zf, ff = zn.cpu().numpy().astype(np.float64), f_train.cpu().numpy().astype(np.float64)
    yf = yn.cpu().numpy()
    lrows = [
        ("hand-written per-sample loop", median_seconds(hand_loop, max(3, r // 3)), ""),
        (
            "LVQ sequential",
            median_seconds(lambda: lvq_epoch("sequential", 800), max(3, r // 3)),
            "",
        ),
        ("LVQ vectorized, batch 64", median_seconds(lambda: lvq_epoch("vectorized", 64), r), ""),
        ("LVQ vectorized, full batch", median_seconds(lambda: lvq_epoch("vectorized", 800), r), ""),
        (
            "sklearn NearestCentroid.fit",
            median_seconds(lambda: NearestCentroid().fit(zf, yf), r),
            "",
        ),
        (
            "sklearn LDA(eigen).fit, Y",
            median_seconds(lambda: LinearDiscriminantAnalysis(solver="eigen").fit(zf, yf), r),
            f"on the {zf.shape[1]}-d projected features",
        ),
        (
            "sklearn LDA(eigen).fit, 256-d",
            median_seconds(
                lambda: LinearDiscriminantAnalysis(solver="eigen", shrinkage=1e-3).fit(ff, yf), r
            ),
            "raw log-power features",
        ),
        (
            "FisherProjection.fit, 256-d",
            median_seconds(lambda: FisherProjection().fit(f_train, y_train, shrinkage=1e-3), r),
            "same features",
        ),
    ]
    print_table(
        f"3. one training epoch, N={len(yn)} features of dimension {zn.shape[1]}, "
        f"{q.shape[0]} exemplars",
        lrows,
    )


if __name__ == "__main__":
    main()
