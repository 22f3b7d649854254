"""The README's result tables, rendered from a training job's ``results.json``.

The README shows numbers; these functions make them, so that a table can be regenerated from
the committed results (``scripts/readme_tables.py``) and a test can check that the README
still agrees with them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from torchreal.evaluation import (
    PAPER_STDS,
    PAPER_TABLE1,
    PAPER_TABLE2,
    PROPORTIONAL_FLOORS,
    bayes_estimate,
)

__all__ = [
    "accuracy_markdown",
    "bayes_check_markdown",
    "costs_markdown",
    "curves_markdown",
    "headline_markdown",
    "knots_markdown",
    "markdown_tables",
    "protocols_markdown",
    "refinement_markdown",
    "replace_block",
    "reproduction_markdown",
    "scaling_markdown",
    "structures_detail_markdown",
    "structures_options_markdown",
    "structures_markdown",
    "structures_sampling_markdown",
    "structures_smooth_markdown",
]

_ROWS = (
    ("uniform", "noise_aware"),
    ("centre", "noise_aware"),
    ("smooth", "noise_aware"),
    ("training", "noise_aware"),
    ("uniform", "faithful"),
    ("centre", "faithful"),
)


def _snr(value: str | float) -> str:
    """An SNR as the tables write it: ``inf`` as stored in JSON, a number in its shortest form."""
    return value if isinstance(value, str) else f"{value:g}"


def _percent(rows: list[dict[str, Any]]) -> list[str]:
    return [f"{100 * row['accuracy']:.1f}" for row in rows]


def _line(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def markdown_tables(results: Mapping[str, Any], *, paper: bool = True) -> str:
    """Tables 1 and 2 of a run as Markdown, percent correct, one row per test set and variant.

    Args:
        results: a ``results.json`` of the training job.
        paper: add the paper's rows (for the station; another structure has no paper row).
    """
    snrs = [row["snr"] for row in results[results["variant"]]["uniform"]["fixed_noise"]]
    table1 = [_line(["test set, variant", *(f"SNR {_snr(s)}" for s in snrs)])]
    table1.append(_line(["---"] * (len(snrs) + 1)))
    if paper:
        table1.append(
            _line(
                ["paper, Table 1 (64 random cases)", *(f"{v:.2f}" for v in PAPER_TABLE1.values())]
            )
        )
    for name, variant in _ROWS:
        if variant in results and name in results[variant]:
            rows = results[variant][name]["fixed_noise"]
            table1.append(_line([f"{name}, {variant}", *_percent(rows)]))
    for name, rows in bayes_estimate(results).items():
        table1.append(_line([f"Bayes estimate, {name}", *_percent(rows)]))
    proportional = results[results["variant"]]["uniform"]["proportional_noise"]
    header = [
        f"{100 * r['level']:.0f} %" + (f", MNL {r['floor']:.0e}" if i % 4 == 0 else "")
        for i, r in enumerate(proportional)
    ]
    table2 = [_line(["test set, variant", *header]), _line(["---"] * (len(header) + 1))]
    if paper:
        values = [
            f"{PAPER_TABLE2[f][lvl]:.2f}" for f in PROPORTIONAL_FLOORS for lvl in PAPER_TABLE2[f]
        ]
        table2.append(_line(["paper, Table 2", *values]))
    for name, variant in _ROWS[:3] + _ROWS[4:5]:
        if variant in results and name in results[variant]:
            rows = results[variant][name]["proportional_noise"]
            table2.append(_line([f"{name}, {variant}", *_percent(rows)]))
    blocks = ["\n".join(table1), "\n".join(table2)]
    absolute = results[results["variant"]]["uniform"].get("absolute_noise")
    if paper and absolute:
        header = [f"std {r['std']:.1e} (SNR {r['snr']:.1f} here)" for r in absolute]
        table3 = [_line(["test set, variant", *header]), _line(["---"] * (len(header) + 1))]
        paper_values = [PAPER_TABLE1.get(PAPER_STDS.get(r["std"], math.nan)) for r in absolute]
        table3.append(_line(["paper, Table 1", *(_cell(v, 2, 1.0) for v in paper_values)]))
        for name, variant in (_ROWS[0], _ROWS[1], _ROWS[4], _ROWS[5]):
            if variant in results and name in results[variant]:
                rows = results[variant][name]["absolute_noise"]
                table3.append(_line([f"{name}, {variant}", *_percent(rows)]))
        blocks.append("\n".join(table3))
    return "\n\n".join(blocks)


def _protocol(results: Mapping[str, Any]) -> str:
    noise = results.get("training_noise") or {}
    snrs = ", ".join(_snr(s) for s in noise.get("snrs", []))
    text = f"SNR {snrs}" if snrs else "?"
    if noise.get("levels"):
        levels = ", ".join(f"{100 * v:g} %" for v in noise["levels"])
        text += f"; proportional {levels} (MNL {noise['floor']:g})"
    return text


def protocols_markdown(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """The noise-aware variant on uniform draws, one row per training protocol.

    Args:
        runs: ``{label: results.json}`` of paper-config jobs that differ in what the
            noise-aware variant was trained on (``results["training_noise"]``).
    """
    first = next(iter(runs.values()))["noise_aware"]["uniform"]
    snrs = [r["snr"] for r in first["fixed_noise"]]
    stds = [r["std"] for r in first["absolute_noise"]]
    header = [
        "trained on",
        *(f"SNR {_snr(s)}" for s in snrs),
        *(f"std {s:.1e}" for s in stds),
    ]
    lines = [_line(header), _line(["---"] * len(header))]
    paper = [*PAPER_TABLE1.values()][: len(snrs)]
    absolute = [PAPER_TABLE1.get(PAPER_STDS.get(s, math.nan)) for s in stds]
    lines.append(_line(["paper, Table 1", *(_cell(v, 2, 1.0) for v in paper + absolute)]))
    for label, results in runs.items():
        uniform = results["noise_aware"]["uniform"]
        cells = _percent(uniform["fixed_noise"]) + _percent(uniform["absolute_noise"])
        lines.append(_line([f"{label}: {_protocol(results)}", *cells]))
    table2_header = [
        "trained on",
        *(
            f"{100 * r['level']:.0f} %" + (f", MNL {r['floor']:.0e}" if i % 4 == 0 else "")
            for i, r in enumerate(first["proportional_noise"])
        ),
    ]
    table2 = [_line(table2_header), _line(["---"] * len(table2_header))]
    values = [f"{PAPER_TABLE2[f][lvl]:.2f}" for f in PROPORTIONAL_FLOORS for lvl in PAPER_TABLE2[f]]
    table2.append(_line(["paper, Table 2", *values]))
    for label, results in runs.items():
        rows = results["noise_aware"]["uniform"]["proportional_noise"]
        table2.append(_line([f"{label}: {_protocol(results)}", *_percent(rows)]))
    return "\n".join(lines) + "\n\n" + "\n".join(table2)


def _cell(value: Any, digits: int = 1, scale: float = 100.0) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    text = f"{scale * value:.{digits}f}"
    # A value that rounds to zero reads 0, not -0.
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def accuracy_markdown(results: Mapping[str, Any], *, matched: str | None = None) -> str:
    """``benchmarks/accuracy.py``'s JSON as Markdown: one accuracy table per protocol.

    Methods as rows, Table 1's SNRs and Table 2's settings as columns, percent correct.

    Args:
        results: the JSON.
        matched: a method that saw a subset of the records (``torchreal-refine``): show every
            method's accuracy on exactly that subset instead (``results["matched"]``), leaving
            out the methods that saw fewer records.
    """
    blocks = []
    for protocol in ("uniform", "centre"):
        rows = results[protocol] if matched is None else results["matched"][matched][protocol]
        settings = list(results.get("settings") or next(iter(rows.values())))
        lines = [_line([f"{protocol}, method", *settings]), _line(["---"] * (len(settings) + 1))]
        records = results.get("records", {})
        least = records.get(matched, {}).get("total", 0) if matched is not None else 0
        for method, values in rows.items():
            if records.get(method, {}).get("total", least) < least:
                continue  # saw fewer records than the subset: it has no number on all of them
            lines.append(_line([method, *(_cell(values.get(key)) for key in settings)]))
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


HEADLINE_METHODS = (
    "torchreal-noise-aware",
    "torchreal-refine",
    "lda-nearest-centroid",
    "knn",
    "mlp",
    "sbi-npe",
    "bayes-estimate",
)


def headline_markdown(
    results: Mapping[str, Any], methods: tuple[str, ...] = HEADLINE_METHODS
) -> str:
    """The README's table: the paper's Table 1 beside ``methods`` on the uniform test patterns.

    Args:
        results: ``benchmarks/accuracy.py``'s JSON; its Table 1 settings (the SNRs) are the
            columns, and every method is scored on every uniform record it saw.
        methods: the rows after the paper's, in order.
    """
    snrs = [key for key in results["settings"] if "/" not in key]  # Table 2's are "level/floor"
    header = ["uniform test patterns", *(f"SNR {s}" for s in snrs), "records, all settings"]
    lines = [_line(header), _line(["---"] * len(header))]
    paper = [f"{v:.2f}" for v in [*PAPER_TABLE1.values()][: len(snrs)]]
    lines.append(_line(["paper, Table 1", *paper, "64 cases"]))
    for method in methods:
        values = results["uniform"][method]
        records = results.get("records", {}).get(method, {}).get("uniform", "-")
        lines.append(_line([method, *(_cell(values.get(key)) for key in snrs), str(records)]))
    return "\n".join(lines)


def costs_markdown(results: Mapping[str, Any]) -> str:
    """Calibration (ECE), the smallest 90 % class sets, seconds and records of every method."""
    header = ["method", "ECE", "90 % set: size", "hit %", "fit s", "s / response", "records"]
    lines = [_line(header), _line(["---"] * len(header))]
    for method in results["uniform"]:
        sets = results.get("sets", {}).get(method) or {}
        seconds = results.get("seconds", {}).get(method) or {}
        records = results.get("records", {}).get(method) or {}
        ece = results.get("calibration", {}).get(method)
        fit, per = seconds.get("fit"), seconds.get("per_response")
        lines.append(
            _line(
                [
                    method,
                    "-" if ece is None else f"{ece:.3f}",
                    "-" if not sets else f"{sets['size']:.2f}",
                    _cell(sets.get("hit_rate")) if sets else "-",
                    "-" if fit is None else f"{fit:.1f}",
                    "-" if per is None else f"{per:.3g}",
                    str(records.get("total", "-")),
                ]
            )
        )
    return "\n".join(lines)


def refinement_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/refinement.py``'s JSON: the rounds and the fit, per simulation spent."""
    header = ["", "simulations", "band width", "band holds the truth %", "curve error"]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, row in results["summary"].items():
        lines.append(
            _line(
                [
                    name,
                    f"{row['simulations']:.0f}",
                    f"{row['band_width']:.3f}",
                    _cell(row["band_holds_truth"], 0),
                    f"{row['curve_error']:.4f}",
                ]
            )
        )
    return "\n".join(lines)


def curves_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/curves.py``'s JSON: curve errors on smooth curves and band coverage."""
    first = next(iter(results["snrs"].values()))
    names = list(first["curve_error"])
    header = ["SNR", *names, "band holds %", "band holds % (finer knots)"]
    lines = [_line(header), _line(["---"] * len(header))]
    for snr, row in results["snrs"].items():
        errors = [f"{row['curve_error'][name]:.4f}" for name in names]
        coverage = [_cell(row["band_coverage"], 0), _cell(row["band_coverage_fine"], 0)]
        lines.append(_line([snr, *errors, *coverage]))
    return "\n".join(lines)


def reproduction_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/reproduction.py``'s JSON: the faithful variant with one change per row."""
    snrs = [row["snr"] for row in next(iter(results["rows"].values()))["fixed_noise"]]
    header = [
        "row",
        "what changed",
        *(f"SNR {_snr(s)}" for s in snrs),
    ]
    lines = [_line(header), _line(["---"] * len(header))]
    lines.append(_line(["paper", "Table 1", *(f"{v:.2f}" for v in PAPER_TABLE1.values())]))
    for name, row in results["rows"].items():
        cells = [_cell(r["accuracy"]) for r in row["fixed_noise"]]
        lines.append(_line([f"`{name}`", row["note"], *cells]))
    features = results.get("features")
    if not features:
        return "\n".join(lines)
    distance = features["median_nearest_class_distance"]
    header = [
        "noise",
        "log-power curve under the noise's power %",
        "projected shift / class distance (median, mean)",
        "mean shift / shift (bias)",
        "noise / clean within-class variance along the Fisher directions (min, median, max)",
    ]
    diagnostics = [_line(header), _line(["---"] * len(header))]
    for snr in ("30", "7.5"):
        row = features[snr]
        ratio = sorted(row["noise_over_within_variance_per_component"])
        diagnostics.append(
            _line(
                [
                    f"SNR {snr}",
                    _cell(row["share_of_curve_under_noise"]),
                    f"{row['median_projected_shift'] / distance:.1f}, "
                    f"{row['mean_projected_shift'] / distance:.1f}",
                    f"{row['bias']:.2f}",
                    f"{ratio[0]:.0f}, {ratio[len(ratio) // 2]:.0f}, {ratio[-1]:.0f}",
                ]
            )
        )
    counts = features["within_scatter_eigenvalues_over_largest"]
    spectrum = ", ".join(f"{n} above {k}" for k, n in counts.items())
    return (
        "\n".join(lines)
        + "\n\n"
        + "\n".join(diagnostics)
        + "\n\nEigenvalues of the clean within-class scatter of the 256 features, as a fraction"
        + f" of the largest: {spectrum}."
    )


def bayes_check_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/bayes_check.py``'s JSON: the linearised and the sampled Bayes decisions."""
    header = [
        "case",
        "SNR",
        "right, linearised %",
        "right, sampled %",
        "same class %",
        "total variation",
        "ESS",
        "nonlinearity",
    ]
    lines = [_line(header), _line(["---"] * len(header))]
    for row in results["checks"]:
        lines.append(
            _line(
                [
                    str(row["case"]),
                    f"{row['snr']:g}",
                    _cell(row["linearized_correct"]),
                    _cell(row["sampled_correct"]),
                    _cell(row["agreement"]),
                    f"{row['mass_difference']:.3f}",
                    f"{row['effective_samples_median']:.0f}",
                    f"{row['nonlinearity']:.2g}",
                ]
            )
        )
    errors = [_line(["SNR", "estimate %", "standard error (cases)", "standard error (binomial)"])]
    errors.append(_line(["---"] * 4))
    for snr, row in results["sampling_error"].items():
        errors.append(
            _line(
                [
                    snr,
                    _cell(row["accuracy"]),
                    _cell(row["standard_error_cases"]),
                    _cell(row["standard_error_binomial"]),
                ]
            )
        )
    return "\n".join(lines) + "\n\n" + "\n".join(errors)


def knots_markdown(knots: Mapping[str, Any], runs: Mapping[str, Mapping[str, Any]]) -> str:
    """``benchmarks/knots.py``'s JSON and a job run per knot placement, side by side.

    Args:
        knots: the time per segment of each placement (``"current"``, ``"proposed"``).
        runs: ``{placement: results.json}`` of paper-scale jobs on those knots.
    """
    names = list(knots["knots"])
    count = len(knots["knots"][names[0]])
    header = ["knots", "rad/s", *(f"time in segment {k + 1} %" for k in range(count))]
    header.append(f"past knot {count} %")
    lines = [_line(header), _line(["---"] * len(header))]
    for name in names:
        values = ", ".join(f"{v:.3g}" for v in knots["knots"][name])
        shares = [_cell(v) for v in knots["segment_times"][name]["mean"]]
        lines.append(_line([name, values, *shares]))
    header = ["knots", "classes"]
    keys = ("uniform", "centre", "smooth")
    snrs = ("inf", 15.0, 7.5)
    header += [f"{k}, SNR {_snr(s)}" for k in keys for s in snrs]
    table = [_line(header), _line(["---"] * len(header))]
    for name, results in runs.items():
        cells = [str(results["num_classes"])]
        for key in keys:
            rows = {r["snr"]: r["accuracy"] for r in results["noise_aware"][key]["fixed_noise"]}
            cells += [_cell(rows.get(snr)) for snr in snrs]
        table.append(_line([name, *cells]))
    return "\n".join(lines) + "\n\n" + "\n".join(table)


ROBUSTNESS_HEADLINE = (
    "well-specified, SNR 30",
    "stiffness +2 %",
    "inertia +2 %",
    "gain +10 %",
    "offset 10 % rms",
    "trigger +0.1 s",
    "pink noise, SNR 15",
)
"""The conditions the README's robustness table shows (the docs show them all)."""


def robustness_markdown(results: Mapping[str, Any], *, conditions: Any = None) -> str:
    """``benchmarks/robustness.py``'s JSON: percent correct per condition and structure.

    Each cell reads first stage / refine / refine with the nuisances (where the JSON holds
    them, the emulated decision after the first stage, and refine with the frequency scale in
    the stiffness group's place after the nuisances); the last row
    gives the misfit test (with the nuisances) at its calibrated threshold: the false alarms on
    well-specified records and the share of another structure's records detected.

    Args:
        results: the JSON.
        conditions: the rows; default every condition of the first structure.
    """
    structures = results["structures"]
    names = list(structures)
    rows = conditions or list(next(iter(structures.values()))["conditions"])
    first = next(iter(structures.values()))["conditions"][rows[0]]
    keys: tuple[str, ...] = ("first_stage", "refine", "refine_nuisance")
    titles = ["first", "refine", "+ nuisances"]
    if "refine_frequency" in first:
        keys += ("refine_frequency",)
        titles[2:] = ["+ group", "+ frequency"]
    if "emulated" in first:
        keys = (keys[0], "emulated", *keys[1:])
        titles.insert(1, "emulated")
    title = " / ".join(titles)
    header = ["condition", *(f"{name}: {title}" for name in names)]
    lines = [_line(header), _line(["---"] * len(header))]
    for condition in rows:
        cells = []
        for name in names:
            row = structures[name]["conditions"][condition]
            cells.append(" / ".join(_cell(row[key], 0) for key in keys))
        lines.append(_line([condition, *cells]))
    misfit = []
    for name in names:
        test = structures[name]["misfit"]["refine_nuisance"]
        misfit.append(
            f"{_cell(test['false_alarm_at_calibrated'], 0)} % false alarms, "
            f"{_cell(test['detection_at_calibrated'], 0)} % detected"
        )
    lines.append(_line(["misfit test, 1 % setting", *misfit]))
    return "\n".join(lines)


def robustness_aims_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/robustness.py``'s aims: refine with the nuisances on the aims' own records.

    One row per structure: percent correct with the stiffness group and with the frequency
    scale, well-specified / stiffness +2 % / gain +10 %, the share of the well-specified score
    kept, and whether the issue's aims hold.
    """
    header = [
        "structure",
        "records",
        "group: well / stiffness +2 % / gain +10 %",
        "frequency scale: idem",
        "kept (group)",
        "aims met",
    ]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, entry in results["structures"].items():
        rows = entry["aim_conditions"]  # well-specified, stiffness +2 %, gain +10 %, in order
        cells = [
            " / ".join(_cell(row[key], 0) for row in rows.values())
            for key in ("refine_nuisance", "refine_frequency")
        ]
        kept = entry["aims"]["refine_nuisance_kept"]
        met = entry["aims"]["keeps_95_percent"] and entry["aims"]["detects_95_percent_at_1_percent"]
        lines.append(
            _line(
                [
                    name,
                    str(entry["aim_records"]),
                    *cells,
                    ", ".join(f"{_cell(v, 0)} %" for v in kept.values()),
                    "yes" if met else "no",
                ]
            )
        )
    return "\n".join(lines)


def softening_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/softening.py``'s JSON: the damping ratio against amplitude, per fit.

    The linear spring's two objectives and, where the results hold them, the fits of the
    stiffness and damping realized together (``together_time``, ``together_envelope``).
    """
    fits = {"time": "time-domain fit %", "envelope": "envelope fit %"}
    if "together_time" in results:
        fits |= {
            "together_time": "stiffness + damping, time %",
            "together_envelope": "stiffness + damping, envelope %",
        }
    header = ["rate amplitude (m/s)", "truth %", *fits.values()]
    lines = [_line(header), _line(["---"] * len(header))]
    columns = [results["amplitude"], results["truth"]]
    columns += [results[name]["damping_ratio"] for name in fits]
    for n, row in enumerate(zip(*columns, strict=True)):
        if n % 2:  # every other amplitude: the table stays short
            continue
        amplitude, *ratios = row
        lines.append(_line([f"{amplitude:.3g}", *(f"{100 * r:.3f}" for r in ratios)]))
    names = {
        "time": "time",
        "envelope": "envelope",
        "together_time": "stiffness + damping, time",
        "together_envelope": "stiffness + damping, envelope",
    }
    summary = [
        f"{names[fit]}: largest error {100 * results[fit]['largest_relative_error']:.1f} %, "
        f"misfit ratio {results[fit]['misfit_ratio']:.2f}"
        f"{' (flagged)' if results[fit]['misfit'] else ''}"
        f"{'' if results[fit].get('converged', True) else ' (budget spent)'}"
        for fit in fits
    ]
    spread = results.get("together_time_spread")
    if spread is not None:
        largest = spread["largest_relative_error"]
        summary.append(
            f"stiffness + damping, time, on {len(largest)} other noise draws: largest error "
            f"{100 * min(largest):.1f} to {100 * max(largest):.1f} %"
        )
    return "\n".join(lines) + "\n\n" + "; ".join(summary) + "."


def replace_block(text: str, name: str, content: str) -> str:
    """``text`` with the block named ``name`` replaced by ``content``.

    A block runs from a line ``<!-- generated: name -->`` to ``<!-- end generated -->``.

    Raises:
        ValueError: ``text`` has no such block.
    """
    pattern = re.compile(
        rf"(<!-- generated: {re.escape(name)} -->\n)(.*?)(<!-- end generated -->)", re.DOTALL
    )
    if not pattern.search(text):
        raise ValueError(f"no block '<!-- generated: {name} -->' ... '<!-- end generated -->'")
    return pattern.sub(lambda m: m.group(1) + content.rstrip("\n") + "\n" + m.group(3), text)


def scaling_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/scaling.py``'s JSON: the throughput rows, then the sizing table."""
    header = ["engine", "cores", "seconds", "simulations / s", "time vs local, same cores"]
    lines = [_line(header), _line(["---"] * len(header))]
    for row in results["rows"]:
        engine = "local threads" if row["engine"] == "local" else "Dask LocalCluster"
        lines.append(
            _line(
                [
                    engine,
                    str(row["cores"]),
                    f"{row['seconds']:.1f}",
                    f"{row['simulations_per_second']:.2f}",
                    f"{row['vs_local_same_cores']:.3f}",
                ]
            )
        )
    sizing = results["sizing"]
    per_record = results["refine_simulations_per_record"]
    lines += [
        "",
        f"{results['simulations']} simulations of {results['record_seconds']:g} s station "
        f"records, median of {results['rounds']} alternating rounds; bit-identical responses "
        f"on every row: {'yes' if results['bit_identical'] else 'NO'}. One core simulates "
        f"{sizing['simulations_per_core_hour']:,.0f} station records an hour. Refine takes "
        f"{per_record['4']:g} simulations per record with 4 knots and {per_record['7']:g} with 7 "
        "(`results/curves.json`, SNR 15).",
        "",
    ]
    header = [
        "plan",
        "knots",
        "classes",
        "records refined",
        "design (p x classes)",
        "test sets",
        "refine",
        "simulations",
        "core-hours",
    ]
    lines += [_line(header), _line(["---"] * len(header))]
    for plan in sizing["plans"]:
        lines.append(
            _line(
                [
                    plan["plan"],
                    str(plan["knots"]),
                    str(plan["classes"]),
                    f"{plan['records']:,}",
                    f"{plan['design']:,}",
                    f"{plan['test_sets']:,}",
                    f"{plan['refine']:,}",
                    f"{plan['simulations']:,}",
                    f"{plan['core_hours']:.2f}",
                ]
            )
        )
    return "\n".join(lines)


def _absent(results: Mapping[str, Any], row: str) -> str:
    """The notes of the structures that have no ``row``, as one sentence ("" if none)."""
    notes = {
        entry["notes"][row]
        for entry in results["structures"].values()
        if row not in entry["accuracy"] and row in entry.get("notes", {})
    }
    return f"`{row}` is absent: {'; '.join(sorted(notes))}." if notes else ""


def structures_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/structures.py``'s JSON, compact: a row per structure, a column per SNR.

    Each cell is the first stage / the emulated decision (where it ran) / refine / the Bayes
    estimate, percent correct; the last column is the share of true knot values inside
    refine's band, per knot.
    """
    snrs = results["snrs"]
    level = f"{100 * results['band_level']:.0f} %"
    header = ["structure", "classes", *(f"SNR {s}" for s in snrs), f"{level} band holds, per knot"]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, entry in results["structures"].items():
        rows = entry["accuracy"]
        shown = [r for r in ("first-stage", "emulated", "refine", "bayes-estimate") if r in rows]
        cells = [" / ".join(_cell(rows[row][s], 0) for row in shown) for s in snrs]
        coverage = ", ".join(_cell(c, 0) for c in entry["refine"]["knot_coverage_per_knot"])
        lines.append(_line([name, str(entry["num_classes"]), *cells, coverage]))
    note = _absent(results, "sbi-npe")
    return "\n".join(lines) + (f"\n\n{note}" if note else "")


def structures_smooth_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/structures.py``'s smooth curves: a row per structure and reader.

    Percent correct per SNR of the smooth test curves (curves of another form than the
    model's), with the records each reader saw; the Bayes estimate has no such row.
    """
    snrs = results["snrs"]
    header = ["structure, row", "records", *(f"SNR {s}" for s in snrs)]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, entry in results["structures"].items():
        lines += _reader_lines(name, entry["smooth"], results["rows"], snrs)
    return "\n".join(lines)


def _reader_lines(
    name: str, entry: Mapping[str, Any], rows: list[str], snrs: list[str]
) -> list[str]:
    """One line per row of ``entry["accuracy"]`` that ran: records seen, percent per SNR."""
    lines = []
    for row in rows:
        values = entry["accuracy"].get(row)
        if values is None:
            continue
        records = entry["records"].get(row, "-")
        lines.append(_line([f"{name}, {row}", str(records), *(_cell(values[s]) for s in snrs)]))
    return lines


def structures_detail_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/structures.py``'s JSON in full: every row, then each structure's aims."""
    snrs = results["snrs"]
    header = ["structure, row", "records", *(f"SNR {s}" for s in snrs)]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, entry in results["structures"].items():
        lines += _reader_lines(name, entry, results["rows"], snrs)
        for label, key in (
            ("first-stage", "first_stage_on_refine_records"),
            ("bayes-estimate", "bayes_on_refine_records"),
        ):
            subset = entry.get(key)
            if subset is None:  # a JSON from before the paired estimate
                continue
            lines.append(
                _line(
                    [f"{name}, {label} on refine's records", str(entry["records"]["refine"])]
                    + [_cell(subset[s]) for s in snrs]
                )
            )
    emulated = all("emulated_minus_bayes" in e["aims"] for e in results["structures"].values())
    header = [
        "structure",
        "first stage - Bayes, worst",
        "cleaner worse by",
        *(["emulated - Bayes, worst", "emulated: cleaner worse by"] if emulated else []),
        "refine - Bayes on its records, worst",
        "band holds, per knot %",
        "refine converged %",
        "simulations / record",
    ]
    aims = [_line(header), _line(["---"] * len(header))]
    for name, entry in results["structures"].items():
        met = entry["aims"]
        refine = entry["refine"]

        def mark(ok: bool) -> str:
            return "" if ok else " (missed)"

        coverage = ", ".join(_cell(c, 0) for c in refine["knot_coverage_per_knot"])
        aims.append(
            _line(
                [
                    name,
                    _cell(min(met["first_stage_minus_bayes"].values()))
                    + mark(met["first_stage_within_3_of_bayes"]),
                    _cell(met["cleaner_worse_by_at_most"]) + mark(met["never_2_worse_on_cleaner"]),
                    *(
                        [
                            _cell(min(met["emulated_minus_bayes"].values()))
                            + mark(met["emulated_within_3_of_bayes"]),
                            _cell(met["emulated_cleaner_worse_by_at_most"])
                            + mark(met["emulated_never_2_worse_on_cleaner"]),
                        ]
                        if emulated
                        else []
                    ),
                    _cell(min(met["refine_minus_bayes"].values()))
                    + mark(met["refine_within_1_of_bayes"]),
                    coverage + mark(met["coverage_85_95_at_every_knot"]),
                    _cell(refine.get("converged"), 0),
                    f"{refine['mean_simulations']:.0f}",
                ]
            )
        )
    note = _absent(results, "sbi-npe")
    return "\n".join(lines) + "\n\n" + "\n".join(aims) + (f"\n\n{note}" if note else "")


def structures_options_markdown(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """The first stage of several ``benchmarks/structures.py`` runs, one per training option.

    Args:
        runs: ``{label: the JSON}``; every run holds the same structures and SNRs.
    """
    first = next(iter(runs.values()))
    snrs = first["snrs"]
    header = ["structure", "training", *(f"SNR {s}" for s in snrs), "cleaner worse by"]
    lines = [_line(header), _line(["---"] * len(header))]
    for name in first["structures"]:
        for label, results in runs.items():
            entry = results["structures"][name]
            values = entry["accuracy"]["first-stage"]
            worse = entry["aims"]["cleaner_worse_by_at_most"]
            lines.append(_line([name, label, *(_cell(values[s]) for s in snrs), _cell(worse)]))
    return "\n".join(lines)


def first_stage_markdown(result: Mapping[str, Any], which: str = "uniform") -> str:
    """``benchmarks/first_stage.py``'s JSON: a line per structure and first stage, percent
    correct on the ``which`` set per SNR."""
    snrs = result["snrs"]
    header = ["structure", "first stage", "patterns", *(f"SNR {s}" for s in snrs)]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, rows in result["structures"].items():
        for variant, row in rows.items():
            cells = [f"{100 * row[which][s]:.1f}" for s in snrs]
            lines.append(_line([name, variant, str(row["training_patterns"]), *cells]))
    return "\n".join(lines)


def refine_regulariser_markdown(result: Mapping[str, Any]) -> str:
    """``benchmarks/refine_regulariser.py``'s JSON: a line per structure and factor."""
    header = [
        "structure",
        "regulariser factor",
        "correct %",
        "converged %",
        "simulations, mean",
        "simulations, most",
        "s per record",
    ]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, rows in result["structures"].items():
        for factor, row in rows.items():
            cells = [
                name,
                factor,
                _cell(row["correct"]),
                _cell(row["converged"]),
                f"{row['mean_simulations']:.1f}",
                str(row["most_simulations"]),
                f"{row['mean_seconds']:.2f}",
            ]
            lines.append(_line(cells))
    return "\n".join(lines)


_SAMPLED_AIMS = {
    "first_stage_minus_bayes": "first stage - Bayes estimate (aim >= -3)",
    "first_stage_minus_sbi": "first stage - sbi-npe (aim >= 0)",
    "emulated_minus_bayes": "emulated - Bayes estimate (aim >= -3)",
    "emulated_minus_sbi": "emulated - sbi-npe (aim >= 0)",
    "refine_minus_bayes": "refine - Bayes on its records (aim >= -1)",
}


def structures_sampling_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/structures.py``'s aims with their sampling error, percentage points.

    Each cell is a difference and the half-width of its interval (``z`` standard errors, the
    test cases the sampling units), marked where the aim is missed, and whether by less than
    that half-width (within sampling error); then the band's coverage per knot, likewise.
    """
    snrs = results["snrs"]
    marks = {"met": "", "within sampling error": " (within error)", "missed": " (missed)"}

    def cell(value: float, se: float, z: float, verdict: str, digits: int = 1) -> str:
        return f"{_cell(value, digits)} ± {_cell(z * se, digits)}{marks[verdict]}"

    def aim_lines(name: str, sampled: Mapping[str, Any]) -> list[str]:
        out = []
        for key, label in _SAMPLED_AIMS.items():
            if key not in sampled:
                continue
            by_snr, verdicts = sampled[key], sampled["verdicts"][key]
            cells = [
                cell(by_snr[s]["difference"], by_snr[s]["se"], sampled["z"], verdicts[s])
                for s in snrs
            ]
            out.append(_line([f"{name}, {label}", *cells]))
        return out

    header = ["structure, aim", *(f"SNR {s}" for s in snrs)]
    lines = [_line(header), _line(["---"] * len(header))]
    widest = 0
    for name, entry in results["structures"].items():
        lines += aim_lines(name, entry["sampling"])
        widest = max(widest, len(entry["sampling"]["coverage_per_knot"]))
    pooled = results.get("pooled")  # a JSON from before the pooled differences has none
    if pooled is not None:
        lines += aim_lines(f"mean of {len(pooled['structures'])}", pooled)
    header = ["structure", *(f"knot {k + 1}" for k in range(widest))]
    lines += ["", _line(header), _line(["---"] * len(header))]
    for name, entry in results["structures"].items():
        sampled = entry["sampling"]
        shares, verdicts = sampled["coverage_per_knot"], sampled["verdicts"]["coverage_per_knot"]
        cells = [
            cell(c["share"], c["se"], sampled["z"], v, 0)
            for c, v in zip(shares, verdicts, strict=True)
        ]
        lines.append(_line([name, *cells, *([""] * (widest - len(cells)))]))
    return "\n".join(lines)
