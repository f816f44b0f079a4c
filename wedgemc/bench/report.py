"""Targets, the printed table and the JSON line of ``wedgemc bench`` (see :mod:`wedgemc.bench.suite`)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

GIB = 1024 ** 3
#: "A few closed-form evaluations" per event, as a number for the pass/fail line.
FEW_CLOSED_FORMS = 5.0


def evaluate_targets(result: dict[str, Any]) -> dict[str, Any]:
    """The engine's performance targets with the measured values and ``met`` (``None``: not measured)."""
    loads = result["workloads"]
    scipy = {k: {"ratio": w["engine_vs_scipy"], "equal": w["scipy"]["equal_classification"]}
             for k, w in loads.items()}
    eventful = {k: w["event_in_closed_forms"] for k, w in loads.items() if k != "a"}
    scaling = {k: w["scaling"] for k, w in loads.items() if len(w["sizes"]) > 1}
    million = result.get("million") or {}
    rss = million.get("peak_rss_bytes")
    roofline = loads["a"]["engine_vs_roofline"] if "a" in loads else None
    return {
        "engine_1000x_scipy": {"values": scipy, "met": all(v["ratio"] >= 1000 and v["equal"] == 1.0
                                                          for v in scipy.values())},
        "a_half_of_roofline": {"value": roofline, "met": None if roofline is None else roofline >= 0.5},
        "event_cost_few_closed_forms": {"values": eventful, "threshold": FEW_CLOSED_FORMS,
                                        "met": all(v <= FEW_CLOSED_FORMS for v in eventful.values())
                                        if eventful else None},
        "linear_scaling_1_3": {"values": scaling, "met": all(v <= 1.3 for v in scaling.values())
                               if scaling else None},
        "million_under_4_gib": {"value": rss, "met": None if rss is None else rss < 4 * GIB},
    }


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_line(result: dict[str, Any]) -> str:
    """All figures as one JSON line (NaN and infinities as ``null``)."""
    return json.dumps(_plain(result), separators=(",", ":"))


def _rate(value: float) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(value) >= scale:
            return f"{value / scale:.3g}{suffix}"
    return f"{value:.3g}"


def _met(flag: bool | None) -> str:
    return "not measured" if flag is None else ("MET" if flag else "NOT MET")


def format_report(result: dict[str, Any]) -> str:
    """The readable table of a benchmark result."""
    m, s = result["machine"], result["settings"]
    periods = s["transient_periods"] + s["record_periods"]
    load = m.get("load_average_start") or [math.nan]
    out = [
        f"wedgemc bench: Taichi {m.get('taichi')} on {m['arch']}"
        + (f" ({m['gpu']})" if m.get("gpu") else "")
        + f"; {m['cpu']}, {m['cores']} cores, {m['machine']}, {m['taichi_cpu_threads']} Taichi CPU threads",
        f"load average at start {load[0]:.2f}, at end {(m.get('load_average_end') or [math.nan])[0]:.2f} "
        "(other processes share the machine when these exceed 0)",
        f"{s['transient_periods']} transient + {s['record_periods']} record periods per instance; "
        "rates in instance-periods per second (ip/s); scipy loop: " + s["scipy"],
        "cpu use: the kernel's CPU time / (wall time x Taichi threads); well below 100% means other "
        "processes took the cores",
        "",
    ]
    header = (f"{'N':>8} {'kernel s':>9} {'classify s':>10} {'kernel ip/s':>11} {'engine ip/s':>11} "
              f"{'roofline ip/s':>13} {'eng/roof':>8} {'ns/step':>8} {'ns/event':>9} {'cpu use':>7}")
    for key, w in result["workloads"].items():
        out.append(f"({key}) {w['description']}: {w['steps_per_period_mean']:.0f} detection steps/period, "
                   f"{w['events_per_instance_period']:.2f} events/period")
        out.append(header)
        for r in w["sizes"]:
            out.append(f"{r['n']:>8} {r['kernel_s']:>9.3f} {r['classify_s']:>10.3f} {_rate(r['kernel_rate']):>11} "
                       f"{_rate(r['engine_rate']):>11} {_rate(r['roofline_rate']):>13} "
                       f"{r['engine_vs_roofline']:>8.3f} {r['ns_per_step']:>8.2f} {r['ns_per_event']:>9.0f} "
                       f"{r['kernel_cpu_use']:>7.0%}")
        for name, label in (("reference", "reference"), ("scipy", "scipy loop")):
            b = w[name]
            ratio = w["engine_vs_" + name]
            out.append(f"  {label:<10} {b['n']:>3} instances {b['seconds']:8.2f} s  {_rate(b['rate']):>7} ip/s   "
                       f"engine/{name} = {ratio:,.0f}x   equal classification {b['equal_classification']:.0%}"
                       f" (family {b['equal_family']:.0%})")
        bd = w["breakdown"]
        out.append(f"  ns per detection step at N={w['sizes'][0]['n']} (best of 2): roofline "
                   f"{bd['roofline_ns_per_step']:.2f}, engine {bd['engine_ns_per_step']:.2f}, engine with a "
                   f"2-period window {bd['engine_without_window_stats_ns_per_step']:.2f}; window statistics "
                   f"{bd['window_stats_ns_per_window_step']:+.2f} per window step")
        out.append(f"  one closed-form evaluation {w['closed_form_ns']:.1f} ns; one event "
                   f"{w['sizes'][-1]['ns_per_event']:.0f} ns = {w['event_in_closed_forms']:.1f} closed-form "
                   f"evaluations;  scaling N={w['scaling_sizes'][1]} vs N={w['scaling_sizes'][0]}: "
                   f"{w['scaling']:.3f}x per instance-period;  peak RSS so far {w['peak_rss_bytes'] / GIB:.2f} GiB")
        statuses = ", ".join(f"{k} {v}" for k, v in w["sizes"][-1]["statuses"].items())
        out.append(f"  statuses at N={w['sizes'][-1]['n']} (fixed transient, possibly slow transients): {statuses}")
        auto = w.get("auto")
        if auto:
            low, high = auto["settled_interval"]
            auto_statuses = ", ".join(f"{k} {v}" for k, v in auto["statuses"].items())
            out.append(f"  auto transient at N={auto['n']}: kernel {auto['kernel_s']:.3g} s (fixed "
                       f"{auto['fixed_kernel_s']:.3g} s), settled {auto['settled_share']:.1%} "
                       f"[{low:.1%}, {high:.1%}], median transient {auto['transient_used_median']:.0f} periods; "
                       f"{auto_statuses}")
        out.append("")
    million = result.get("million")
    if million:
        if "error" in million:
            out.append(f"1e6 run: {million['error']}")
        else:
            out.append(f"workload (a), {million['n']} instances in batches of {million['batch_size']} "
                       f"(integrate_ensemble, child process): {million['seconds']:.1f} s, "
                       f"{_rate(million['rate'])} ip/s, peak RSS {million['peak_rss_bytes'] / GIB:.2f} GiB")
    out.append(f"peak RSS of the benchmark process {result['peak_rss_bytes'] / GIB:.2f} GiB; "
               f"total {result['seconds']:.0f} s")
    t = result["targets"]
    out += ["", "targets:"]
    ratios = ", ".join(f"({k}) {v['ratio']:,.0f}x at {v['equal']:.0%} equal" for k, v in
                       t["engine_1000x_scipy"]["values"].items())
    out.append(f"  engine >= 1000x scipy loop, equal classification: {_met(t['engine_1000x_scipy']['met'])}  [{ratios}]")
    value = t["a_half_of_roofline"]["value"]
    out.append(f"  (a) >= 50% of roofline: {_met(t['a_half_of_roofline']['met'])}  "
               f"[{'-' if value is None else f'{value:.1%}'}]")
    costs = ", ".join(f"({k}) {v:.1f}" for k, v in t["event_cost_few_closed_forms"]["values"].items())
    out.append(f"  event <= {FEW_CLOSED_FORMS:g} closed-form evaluations: "
               f"{_met(t['event_cost_few_closed_forms']['met'])}  [{costs}]")
    scal = ", ".join(f"({k}) {v:.3f}" for k, v in t["linear_scaling_1_3"]["values"].items())
    out.append(f"  linear scaling (<= 1.3x): {_met(t['linear_scaling_1_3']['met'])}  [{scal}]")
    rss = t["million_under_4_gib"]["value"]
    out.append(f"  1e6 instances under 4 GiB: {_met(t['million_under_4_gib']['met'])}"
               + ("" if rss is None else f"  [{rss / GIB:.2f} GiB]"))
    return "\n".join(out)


__all__ = ["FEW_CLOSED_FORMS", "evaluate_targets", "format_report", "json_line"]
