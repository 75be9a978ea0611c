"""Exports a trained HT to ONNX in the htkit model contract (schemas/model.contract.json).

    python -m htkit.ht.export --checkpoint runs/x/best.pt --out model.onnx
        [--scenes <dir>] [--parity-scenes 20] [--htkit BIN] [--no-eval]
    python -m htkit.ht.export --config paper --out paper.onnx      # untrained (seeded), for timing

Inputs / outputs are the contract's names, dtypes and shapes with dynamic A, V and one dynamic
E per relation (opset 17, the CV fixture's). After writing, it runs onnxruntime and PyTorch on
the first --parity-scenes scenes of --scenes (default: the checkpoint's training scenes) and on
a scene with no edges at all, prints the max abs difference of every output and the ORT time
per scene, and fails above --tolerance; then, unless --no-eval, runs
`htkit eval --scenes <dir> --model <out> --model cv` (htkit from --htkit, $HTKIT_BIN or PATH).

The graph's fixed sizes are the contract's with its symbols resolved from the model: t_hst and
t_fut are the config's t_hist / t_fut (a checkpoint's: the time base it was trained on; with
--config: the time base of --scenes), K its modes. --scenes must have that time base (htkit
eval checks it again against the shards it scores).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .. import binary
from ..layout import MODEL_METADATA
from ..torch import ShardDataset, contract_inputs
from . import CONTRACT, RELATIONS
from .model import ABLATIONS, CONFIGS, HT, HTConfig, make_config
from .train import check_time_base, load_model

INPUT_NAMES = [s["name"] for s in CONTRACT["inputs"]]
OUTPUT_NAMES = [s["name"] for s in CONTRACT["outputs"]]
OPSET = 17


class ContractModel(nn.Module):
    """HT with the contract's signature: one scene, 4 tensors + 16 edge lists in, 4 tensors out."""

    def __init__(self, model: HT):
        super().__init__()
        self.model = model

    def forward(self, agent_features, agent_positions, lane_features, lane_positions, *edge_lists):
        edges = dict(zip(RELATIONS, edge_lists, strict=True))
        out = self.model(agent_features, agent_positions, lane_features, lane_positions, edges, layout=None)
        return (out["trajectories"], out["probabilities"], torch.softmax(out["maneuver_logits"], dim=-1),
                out["lane_probabilities"][0])


def dynamic_axes():
    axes = {"agent_features": {0: "A"}, "agent_positions": {0: "A"},
            "lane_features": {0: "V"}, "lane_positions": {0: "V"}}
    for r in RELATIONS:
        axes[r] = {0: f"E_{r}"}
    axes.update({"trajectories": {0: "A"}, "probabilities": {0: "A"}, "maneuver_probabilities": {0: "A"},
                 "lane_probabilities": {0: "A", 1: "V"}})
    return axes


def contract_shape(shape: list[str], cfg: HTConfig) -> list[int | str]:
    """A contract shape with its sizes resolved for the model: numbers, t_hst / t_fut (the
    config's time base) and K as ints; A, V, E stay symbols (dynamic)."""
    sizes = {"t_hst": cfg.t_hist, "t_fut": cfg.t_fut, "K": cfg.k}
    return [int(x) if x.isdigit() else sizes.get(x, x) for x in shape]


def as_torch(inputs: dict) -> tuple:
    return tuple(torch.from_numpy(np.array(inputs[n])) for n in INPUT_NAMES)


def export(model: HT, out: Path, example: dict, trained_on: ShardDataset | None = None):
    """Exports `model` to `out` (the example fixes the inputs' fixed dims). With `trained_on`,
    the file's metadata names the dataset and time base of those shards (`htkit.dataset`,
    `htkit.time_base`): htkit eval refuses the model, by name, on shards of another dataset."""
    wrapper = ContractModel(model).eval()
    with torch.no_grad(), warnings.catch_warnings():
        # The TorchScript exporter (dynamo=False) is deprecated in torch 2.15 but handles the
        # data-dependent pair selection (NonZero) with dynamic A, V, E; see README.
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            wrapper, as_torch(example), str(out), input_names=INPUT_NAMES, output_names=OUTPUT_NAMES,
            dynamic_axes=dynamic_axes(), opset_version=OPSET, dynamo=False, do_constant_folding=True)
    import onnx

    m = onnx.load(str(out))
    onnx.checker.check_model(m)
    # The contract's fixed dims on the graph's outputs (the tracer leaves some symbolic), t_fut
    # and K the model's; A and V named as the contract names them.
    fixed = {s["name"]: contract_shape(s["shape"], model.cfg) for s in CONTRACT["outputs"]}
    for o in m.graph.output:
        dims = o.type.tensor_type.shape.dim
        for d, w in zip(dims, fixed[o.name], strict=True):
            if isinstance(w, int):
                d.ClearField("dim_param")
                d.dim_value = w
            else:
                d.ClearField("dim_value")
                d.dim_param = w
    # The inputs' fixed dims (t_hst among them) are the example's: they must be the contract's.
    fixed = {s["name"]: contract_shape(s["shape"], model.cfg) for s in CONTRACT["inputs"]}
    for i in m.graph.input:
        dims = i.type.tensor_type.shape.dim
        got = [d.dim_value if d.HasField("dim_value") else d.dim_param for d in dims]
        want = fixed[i.name]
        if len(got) != len(want) or any(isinstance(w, int) and g != w for g, w in zip(got, want, strict=True)):
            raise ValueError(f"exported input {i.name} has shape {got}, the contract wants {want} "
                             f"(t_hst {model.cfg.t_hist}): the example scene does not match the model")
    m.producer_name = "htkit.ht.export"
    if trained_on is not None:
        tb = trained_on.time_base
        time_base = {"history_steps": tb.history_steps, "future_steps": tb.future_steps, "tick": tb.tick}
        for key, value in [(MODEL_METADATA["dataset"], trained_on.dataset),
                           (MODEL_METADATA["time_base"], json.dumps(time_base))]:
            entry = m.metadata_props.add()
            entry.key, entry.value = key, value
    onnx.save(m, str(out))


def empty_edge_scene(scene: dict) -> dict:
    inputs = contract_inputs(scene)
    for r in RELATIONS:
        inputs[r] = np.zeros((0, 2), dtype=np.int64)
    return inputs


def parity(model: HT, onnx_path: Path, scenes: list[dict]) -> dict:
    """Max abs difference ORT vs PyTorch per output over the scenes (+ one with no edges), and
    ORT / PyTorch seconds per scene."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = int(os.environ.get("HT_ORT_THREADS", "1"))
    sess = ort.InferenceSession(str(onnx_path), so, providers=["CPUExecutionProvider"])
    wrapper = ContractModel(model).eval()
    cases = [contract_inputs(s) for s in scenes] + [empty_edge_scene(scenes[0])]
    diff = {n: 0.0 for n in OUTPUT_NAMES}
    t_ort = t_pt = 0.0
    for inputs in cases:
        t = time.perf_counter()
        got = sess.run(None, inputs)
        t_ort += time.perf_counter() - t
        t = time.perf_counter()
        with torch.no_grad():
            want = [x.numpy() for x in wrapper(*as_torch(inputs))]
        t_pt += time.perf_counter() - t
        for n, g, w in zip(OUTPUT_NAMES, got, want, strict=True):
            assert g.shape == w.shape, (n, g.shape, w.shape)
            diff[n] = max(diff[n], float(np.abs(g - w).max()) if g.size else 0.0)
    n = len(cases)
    return {"max_abs_diff": diff, "scenes": n,
            "ort_ms_per_scene": 1000 * t_ort / n, "torch_ms_per_scene": 1000 * t_pt / n}


def find_htkit(explicit: str | None) -> str | None:
    """--htkit, else $HTKIT_BIN, else the htkit installed with this package, else PATH's."""
    for c in [explicit, binary()]:
        if c and Path(c).exists():
            return c
    return None


def htkit_env() -> dict:
    """The environment for htkit: ORT_DYLIB_PATH, unless set, is the libonnxruntime of this
    Python's onnxruntime (htkit looks beside its binary and in ./.venv, which a copied binary or
    another working directory miss)."""
    env = dict(os.environ)
    if "ORT_DYLIB_PATH" not in env:
        import onnxruntime

        libs = sorted((Path(onnxruntime.__file__).parent / "capi").glob("libonnxruntime.so*"))
        if libs:
            env["ORT_DYLIB_PATH"] = str(libs[0])
    return env


def run_eval(htkit: str, scenes: str, onnx_path: Path, out_dir: Path, labels: str | None = None,
             quiet: bool = False) -> dict:
    """htkit eval of the model beside cv into out_dir; quiet: without its summary on stderr (a
    report in a temporary directory, removed at once: its path would name nothing)."""
    cmd = [htkit, "eval", "--scenes", scenes, "--model", str(onnx_path), "--model", "cv", "--out", str(out_dir)]
    if labels:
        cmd += ["--labels", labels]
    if quiet:
        cmd += ["--quiet"]
    subprocess.run(cmd, check=True, env=htkit_env())
    return json.loads((out_dir / "report.json").read_text())


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", help="best.pt / last.pt of htkit.ht.train")
    p.add_argument("--config", choices=sorted(CONFIGS), help="without --checkpoint: export this config untrained")
    p.add_argument("--ablation", default="ht", choices=list(ABLATIONS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p.add_argument("--scenes", help="scene shards for the parity check and eval (default: the checkpoint's)")
    p.add_argument("--labels", help="labels for eval (default: <scenes>/labels)")
    p.add_argument("--parity-scenes", type=int, default=20)
    p.add_argument("--tolerance", type=float, default=1e-3, help="max abs difference allowed (m / probability)")
    p.add_argument("--htkit", help="htkit binary for the eval check (default: $HTKIT_BIN, PATH)")
    p.add_argument("--no-eval", action="store_true")
    p.add_argument("--eval-out", help="report directory of the eval check (default: a temporary one)")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    with torch.no_grad():    # not torch.set_grad_enabled(False): main() is also called in-process (tests)
        _main(args)


def _main(args):
    if args.checkpoint:
        model, state = load_model(args.checkpoint)
        scenes = args.scenes or state["args"]["scenes"]
        ds = ShardDataset(scenes, limit=args.parity_scenes)
        check_time_base(model.cfg, ds, f"--checkpoint {args.checkpoint} on --scenes {scenes}")
        what = f"{args.checkpoint} (epoch {state['epoch']})"
    elif args.config:
        scenes = args.scenes
        if not scenes:
            sys.exit("--scenes is needed without --checkpoint")
        ds = ShardDataset(scenes, limit=args.parity_scenes)
        tb = ds.time_base
        torch.manual_seed(args.seed)
        model = HT(make_config(args.config, args.ablation, t_hist=tb.history_steps, t_fut=tb.future_steps)).eval()
        what = f"untrained {args.config}/{args.ablation} (seed {args.seed})"
    else:
        sys.exit("give --checkpoint or --config")
    sample = list(ds)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"exporting {what} -> {out} (opset {OPSET}, dynamic A, V, E; t_hst {model.cfg.t_hist},"
          f" t_fut {model.cfg.t_fut}, K {model.cfg.k})", flush=True)
    export(model, out, contract_inputs(sample[0]), trained_on=ds)
    res = parity(model, out, sample)
    print("onnxruntime vs PyTorch on", res["scenes"], "scenes (the last with no edges): max abs diff",
          json.dumps({k: float(f"{v:.3g}") for k, v in res["max_abs_diff"].items()}), flush=True)
    print(f"inference: onnxruntime {res['ort_ms_per_scene']:.1f} ms/scene (1 thread),"
          f" PyTorch {res['torch_ms_per_scene']:.1f} ms/scene", flush=True)
    worst = max(res["max_abs_diff"].values())
    if worst > args.tolerance:
        sys.exit(f"parity check failed: max abs diff {worst:.3g} > {args.tolerance}")
    summary = (f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): parity max abs diff {worst:.2g},"
               f" ORT {res['ort_ms_per_scene']:.1f} ms/scene")
    if not args.no_eval:
        htkit = find_htkit(args.htkit)
        if htkit is None:
            print("htkit not found (--htkit, $HTKIT_BIN, PATH): eval check skipped", flush=True)
            summary += ", eval not run (no htkit)"
        else:
            with tempfile.TemporaryDirectory() as tmp:
                report_dir = Path(args.eval_out) if args.eval_out else Path(tmp) / "report"
                labels = args.labels
                report = run_eval(htkit, scenes, out, report_dir, labels, quiet=not args.eval_out)
                if args.eval_out:
                    summary += f", htkit eval accepted it (report {report_dir / 'report.md'})"
                else:
                    agents = report["results"][0]["trajectory"]["agents"]
                    summary += (f", htkit eval accepted it ({agents} agents scored; its report is not kept: "
                                f"--eval-out <dir> keeps it)")
    print(summary, flush=True)


if __name__ == "__main__":
    main()
