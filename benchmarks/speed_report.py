"""The Markdown report of ``speed.py``: the table, and the issue's targets checked on it."""

from __future__ import annotations

TARGET_FPS, TARGET_INT8_SPEEDUP, TARGET_VS_YOLO6D, TARGET_POST_SHARE = 50.0, 1.5, 2.0, 0.10

COLUMNS = (
    "| model | weights | input | prec | thr | params M | GFLOPs | net ms med | net ms p90 "
    "| pre ms | post ms (8 obj) | FPS pipeline | FPS @8 obj | GFLOP/s | peak GFLOP/s | % peak |"
)


def _line(r: dict) -> str:
    H, W = r["input"]
    cells = [
        r["model"], r["weights"], f"{W}x{H}", r["precision"], r["threads"],
        f"{r['params'] / 1e6:.2f}", f"{r['gflops']:.2f}", f"{r['network_ms']['median']:.2f}",
        f"{r['network_ms']['p90']:.2f}", f"{r['preprocess_ms']:.2f}",
        f"{r['postprocess_ms_8_objects']:.2f}", f"{r['fps_pipeline']:.1f}",
        f"{r['fps_8_objects']:.1f}", f"{r['achieved_gflops_per_s']:.0f}",
        f"{r['peak_gflops_per_s']:.0f}", f"{100 * r['peak_fraction']:.0f}%",
    ]  # fmt: skip
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _find(rows: list[dict], **match) -> list[dict]:
    return [r for r in rows if all(r[k] == v for k, v in match.items())]


def _pairs(rows: list[dict]) -> list[tuple[dict, dict]]:
    """(fp32, int8) rows of the same model file, input and threads."""
    pairs = []
    for fp32 in _find(rows, precision="fp32"):
        keys = {k: fp32[k] for k in ("model", "weights", "input", "threads")}
        pairs += [(fp32, int8) for int8 in _find(rows, precision="int8", **keys)]
    return pairs


def targets(rows: list[dict]) -> list[str]:
    """One line per target: measured value, met or missed."""

    def verdict(ok: bool) -> str:
        return "**met**" if ok else "**missed**"

    lines = []
    n416 = _find(rows, model="bislim-n", input=[416, 416], precision="fp32", threads=2)
    for r in n416:
        fps = min(r["fps_8_objects"], r["fps_pipeline"])
        lines.append(
            f"- bislim n, 416, fp32, 2 threads ({r['weights']}) >= {TARGET_FPS:.0f} FPS end to "
            f"end: {fps:.1f} FPS (with 8 objects post-processed) {verdict(fps >= TARGET_FPS)}"
        )
    speedups = [
        (f"{a['model']} {a['input'][1]}x{a['input'][0]} {a['threads']}t",
         a["network_ms"]["median"] / b["network_ms"]["median"])
        for a, b in _pairs(rows)
    ]  # fmt: skip
    if speedups:
        met = [name for name, x in speedups if x >= TARGET_INT8_SPEEDUP]
        listed = ", ".join(f"{name}: {x:.2f}x" for name, x in speedups)
        lines.append(
            f"- INT8 network >= {TARGET_INT8_SPEEDUP}x faster than fp32: met in {len(met)} of "
            f"{len(speedups)} ({listed})"
        )
    for precision in ("fp32", "int8"):
        for s in _find(rows, model="bislim-s", input=[416, 416], precision=precision):
            for y in _find(rows, model="yolo6d-m", input=[416, 416], precision=precision,
                           threads=s["threads"]):  # fmt: skip
                ratio = s["fps_8_objects"] / y["fps_8_objects"]
                lines.append(
                    f"- bislim s >= {TARGET_VS_YOLO6D:.0f}x the FPS of yolo6d at 416 "
                    f"({precision}, {s['threads']} threads): {ratio:.2f}x "
                    f"{verdict(ratio >= TARGET_VS_YOLO6D)}"
                )
    if rows:
        worst = max(rows, key=lambda r: r["post_share_8_objects"])
        over = [r for r in rows if r["post_share_8_objects"] > TARGET_POST_SHARE]
        lines.append(
            f"- post-processing (8 objects) <= {TARGET_POST_SHARE:.0%} of end-to-end time: "
            f"worst {worst['post_share_8_objects']:.1%} ({worst['model']} "
            f"{worst['input'][1]}x{worst['input'][0]} {worst['precision']} {worst['threads']}t), "
            f"{len(over)} of {len(rows)} rows above {verdict(not over)}"
        )
    trained = [r for r in rows if r["weights"] != "untrained"]
    if trained:
        worst = max(trained, key=lambda r: r["post_share_pipeline"])
        lines.append(
            f"- the same for the shipped model's own detections on the images (decode + NMS + "
            f"PnP {worst['postprocess_ms_pipeline']:.2f} ms): worst "
            f"{worst['post_share_pipeline']:.1%} ({worst['weights']} {worst['precision']} "
            f"{worst['threads']}t) {verdict(worst['post_share_pipeline'] <= TARGET_POST_SHARE)}"
        )
    return lines


def markdown(record: dict) -> str:
    m, end = record["machine"], record["machine_at_end"]
    lines = [
        "# bislim6d pipeline speed on this CPU",
        "",
        f"{m['cpu']}, {m['cores']} cores; onnxruntime {m['onnxruntime']}, numpy {m['numpy']}, "
        f"OpenCV {m['opencv']}, Python {m['python']}; {m['date']} to {end['date']}; "
        f"load average (1/5/15 min) {m['load_average_1_5_15']} at start, "
        f"{end['load_average_1_5_15']} at end.",
    ]
    if record["note"]:
        lines += ["", f"**{record['note']}**"]
    post = ", ".join(f"{k}: {v['ms']:.2f} ms" for k, v in record["postprocess_8_objects"].items())
    lines += [
        "",
        f"Reproduce: `{record['command']}`. Images: {record['images']}; INT8 and batch-norm "
        f"calibration: {record['calibration']}.",
        "",
        "net: onnxruntime run (median, p90 ms); pre: letterbox + HWC->CHW + /255; post: decode "
        f"+ NMS + PnP of {8} objects on generated raw outputs ({post}); FPS pipeline: "
        "1000 / median of the measured pipeline on the images (untrained models detect "
        "nothing there); FPS @8 obj: 1000 / (pre + net + post with 8 objects). GFLOP/s: conv "
        "GFLOPs / net median; peak: dense 3x3 conv micro-benchmark in onnxruntime at the same "
        "thread count (fp32 Conv, or U8S8 QLinearConv for INT8 rows, GOP/s), measured just "
        "before each model's rows.",
        "",
        COLUMNS,
        "|" + "---|" * 5 + "---:|" * 11,
        *(_line(r) for r in record["rows"]),
        "",
        "## Targets",
        "",
        *targets(record["rows"]),
    ]
    return "\n".join(lines) + "\n"
