"""Run one of the authors' scripts, unchanged, in a working folder of its own, and observe
every Gaussian-process model it fits.

The script's source is executed as it is, one top-level statement after another in one
namespace (which is how Python runs a module), so that the harness can:

- seed Python's ``random``, NumPy's global state and torch before the first statement
  (the scripts never seed; they draw from OS entropy);
- put stand-ins for ``osgeo.gdal`` and ``cv2`` first on ``sys.path`` (``stubs/``);
- switch their per-step figures off (``plotting=False``: a figure object that draws
  nothing; docs/algorithm.md D14), or leave them on for the as-published timing;
- end a policy whose loop stalls (D6: no unvisited cell in its horizon, so it loops
  forever) after ``stall_seconds`` without a new model, record it as ``stall``, and go on
  with the script's next statement, so that the script's later policies still run;
- see every model: :class:`gpytorch.models.ExactGP` construction is observed, and each
  model, once the script has moved on to the next one, is evaluated on every cell of
  the script's grid (posterior mean and latent variance, in the script's float32).

A policy's statements are recognised by the script's own variable names (the ``for
i_train_<suffix>`` loop and the assignment to ``model_<suffix>``, :mod:`.scripts`). A
script that cannot run as it is (the seed paper's, whose BNN half needs deepxde and
hours) runs with a patch kept in the package, applied to the verified file by
:func:`apply_patch`.
"""

from __future__ import annotations

import ast
import builtins
import contextlib
import os
import random
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gpal.reference.scripts import variable

STUBS = Path(__file__).parent / "stubs"
#: Modules the stand-ins replace for the duration of a run.
STUBBED = ("cv2", "osgeo", "osgeo.gdal")


class StallError(Exception):
    """Raised in the script's thread when a policy made no new model for too long."""


class ReferenceRunError(ValueError):
    """The script could not be run (it failed before its first policy); one line."""


@dataclass
class ModelRecord:
    """One model the script fitted, evaluated on every cell once the script left it."""

    policy: str | None
    n_train: int
    created: float  # time.monotonic() at construction
    mean: np.ndarray | None = None
    variance: np.ndarray | None = None
    hyper: dict[str, float] = field(default_factory=dict)


@dataclass
class PolicyRun:
    """What one policy of the script did: its samples in order and how it ended."""

    suffix: str
    order: list[int]
    targets: np.ndarray  # the values its models were trained on, per script cell
    script_rmse: list[float]  # the script's own RMSE per model (D3)
    end: str  # budget, stall, or error: <exception>
    cpu_seconds: float
    wall_seconds: float


@dataclass
class ScriptRun:
    """Everything a run of one script leaves that gpal reads."""

    coords: np.ndarray  # (N, 2) the script's cell coordinates
    truth: np.ndarray  # the script's y_true when its first model was built
    observed: np.ndarray  # the script's y_obs then (its noisy field)
    policies: dict[str, PolicyRun]
    models: list[ModelRecord]
    planned_samples: int  # the script's loop length (sample_iter)
    cpu_seconds: float
    wall_seconds: float


def statement_policy(node: ast.stmt, suffixes: Sequence[str]) -> str | None:
    """The policy suffix a top-level statement belongs to: a ``for i_train_<s> in ...``
    loop, or an assignment to ``model_<s>`` (``i_train`` and ``model`` for the suffix
    ``""``); None for any other statement."""
    if isinstance(node, ast.For) and isinstance(node.target, ast.Name):
        names, base = {node.target.id}, "i_train"
    elif isinstance(node, ast.Assign):
        names = {n.id for t in node.targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        base = "model"
    else:
        return None
    return next((s for s in suffixes if variable(base, s) in names), None)


def apply_patch(script_file: Path, patch_file: Path, out_dir: Path) -> Path:
    """The verified script with ``patch_file`` (a unified diff) applied, written to
    ``out_dir`` under the script's own name; GNU patch does the work and must apply
    every hunk exactly (no fuzz), or the run stops with one line."""
    import shutil
    import subprocess

    if shutil.which("patch") is None:
        raise ReferenceRunError(
            f"{script_file.name} runs patched ({patch_file.name}) and GNU patch is not "
            "installed: install it (apt-get install patch)"
        )
    out = Path(out_dir) / Path(script_file).name
    with Path(patch_file).open("rb") as diff:
        done = subprocess.run(
            ["patch", "--batch", "--fuzz=0", "--quiet", f"--output={out}", str(script_file)],
            stdin=diff,
            capture_output=True,
        )
    if done.returncode != 0:
        reason = (done.stdout + done.stderr).decode(errors="replace").strip().splitlines()
        raise ReferenceRunError(
            f"{patch_file.name} does not apply to {script_file} "
            f"({reason[0] if reason else 'patch failed'}): use the pinned script"
        )
    return out


class _Null:
    """Absorbs every call and attribute: the figures and axes of a run without plotting."""

    def __getattr__(self, name: str) -> _Null:
        return self

    def __call__(self, *args: object, **kwargs: object) -> _Null:
        return self

    def __iter__(self) -> Iterator[_Null]:
        return iter(())


class _NullFigure(_Null):
    def savefig(self, path: object, *args: object, **kwargs: object) -> None:
        """An empty file where the frame would be: the script's video step lists them."""
        Path(str(path)).touch()


class _Observer:
    """Records each model at construction and evaluates the previous one then."""

    def __init__(self, namespace: dict, coords_name: str = "x_true") -> None:
        self.namespace = namespace
        self.coords_name = coords_name
        self.models: list[tuple[ModelRecord, object]] = []
        self.policy: str | None = None
        self.last_progress = time.monotonic()
        self.grid: dict[str, np.ndarray] = {}

    def new_model(self, model: object, n_train: int) -> None:
        self.flush()
        if not self.grid:
            ns = self.namespace
            self.grid = {
                "coords": np.array(ns[self.coords_name], dtype=np.float64)[:, :2].copy(),
                "truth": np.array(ns["y_true"], dtype=np.float64).copy(),
                "observed": np.array(ns["y_obs"], dtype=np.float64).copy(),
            }
        self.models.append((ModelRecord(self.policy, n_train, time.monotonic()), model))
        self.last_progress = time.monotonic()

    def flush(self) -> None:
        """Evaluate the latest model, which the script no longer trains."""
        if not self.models or self.models[-1][1] is None:
            return
        record, model = self.models[-1]
        _evaluate(record, model, self.grid["coords"])
        self.models[-1] = (record, None)


def _evaluate(record: ModelRecord, model: object, coords: np.ndarray) -> None:
    import torch

    x = torch.from_numpy(coords).float()
    model.eval()  # type: ignore[attr-defined]
    with torch.no_grad():
        posterior = model(x)  # type: ignore[operator]
        record.mean = posterior.mean.double().numpy().copy()
        record.variance = posterior.variance.double().numpy().copy()
        kernel = model.covar_module  # type: ignore[attr-defined]
        lengthscale = kernel.base_kernel.lengthscale.double().flatten().numpy()
        record.hyper = {
            "constant": float(model.mean_module.constant.item()),  # type: ignore[attr-defined]
            "noise": float(model.likelihood.noise.item()),  # type: ignore[attr-defined]
            "outputscale": float(kernel.outputscale.item()),
            "lengthscale1": float(lengthscale[0]),
            "lengthscale2": float(lengthscale[-1]),
        }


@contextlib.contextmanager
def _observed_models(observer: _Observer) -> Iterator[None]:
    import gpytorch

    original = gpytorch.models.ExactGP.__init__

    def observed_init(model, train_inputs, train_targets, likelihood):
        n_train = int(train_inputs.shape[0]) if train_inputs is not None else 0
        observer.new_model(model, n_train)
        original(model, train_inputs, train_targets, likelihood)

    gpytorch.models.ExactGP.__init__ = observed_init
    try:
        yield
    finally:
        gpytorch.models.ExactGP.__init__ = original


class _Watchdog(threading.Thread):
    """Interrupts the script's thread (SIGUSR1 -> :class:`StallError`) when it is armed and the
    observer saw no new model for ``seconds``."""

    def __init__(self, observer: _Observer, seconds: float, say=None, every: float = 60.0) -> None:
        super().__init__(daemon=True)
        self.observer, self.seconds = observer, seconds
        self.say, self.every = say, every
        self.armed = False
        self.in_loop = False
        self.done = threading.Event()
        self.main = threading.main_thread().ident

    def arm(self) -> None:
        self.observer.last_progress = time.monotonic()
        self.armed = self.in_loop = True

    def disarm(self) -> None:
        self.armed = self.in_loop = False

    def interrupt(self, signum: int, frame: object) -> None:
        """The SIGUSR1 handler: a stall ends only a policy loop (a late signal is ignored)."""
        if self.in_loop:
            self.in_loop = False
            raise StallError

    def run(self) -> None:
        last_said = time.monotonic()
        while not self.done.wait(min(1.0, self.seconds / 4)):
            if self.say is not None and time.monotonic() - last_said > self.every:
                last_said = time.monotonic()
                self.say(
                    f"policy {self.observer.policy}: {len(self.observer.models)} models so far"
                )
            idle = time.monotonic() - self.observer.last_progress
            if self.armed and idle > self.seconds:
                self.armed = False
                signal.pthread_kill(self.main, signal.SIGUSR1)  # type: ignore[arg-type]


@contextlib.contextmanager
def _script_environment(workdir: Path, argv: Sequence[str], plotting: bool) -> Iterator[None]:
    """The process state a script expects, restored afterwards: its working folder, argv,
    the stand-in modules first on sys.path, stdout (which the scripts redirect to a
    file of their own) and, with plotting off, figures that draw nothing."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    saved = (os.getcwd(), list(sys.argv), list(sys.path), sys.stdout)
    saved_modules = {name: sys.modules.pop(name) for name in STUBBED if name in sys.modules}
    saved_plt = (plt.figure, plt.show)
    os.chdir(workdir)
    sys.argv[:] = list(argv)
    sys.path.insert(0, str(STUBS))
    if not plotting:
        plt.figure = lambda *args, **kwargs: _NullFigure()  # type: ignore[assignment]
        plt.show = lambda *args, **kwargs: None  # type: ignore[assignment]
    try:
        yield
    finally:
        if sys.stdout is not saved[3]:
            with contextlib.suppress(Exception):
                sys.stdout.close()
        os.chdir(saved[0])
        sys.argv[:], sys.path[:], sys.stdout = saved[1], saved[2], saved[3]
        for name in STUBBED:
            sys.modules.pop(name, None)
        sys.modules.update(saved_modules)
        plt.figure, plt.show = saved_plt  # type: ignore[assignment]
        plt.close("all")


def _cap(namespace: dict, iterations: int, order_variable: str, blind: bool) -> None:
    """Cut the script's loop to ``iterations`` (short test runs): its ``sample_iter``
    once set, or for a science-blind script its path, to its ``n_start`` initial samples
    plus ``iterations``, once both are set (before its loop reads the path's length)."""
    if "sample_iter" in namespace:
        namespace["sample_iter"] = min(int(namespace["sample_iter"]), iterations)
    if blind and "n_start" in namespace and order_variable in namespace:
        namespace[order_variable] = namespace[order_variable][: namespace["n_start"] + iterations]


def seed_everything(seed: int) -> None:
    """The three generators the scripts draw from, seeded from the trial's seed."""
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def run_script(
    path: Path,
    argv: Sequence[str],
    workdir: Path,
    suffixes: Sequence[str],
    seed: int,
    stall_seconds: float = 30.0,
    plotting: bool = False,
    progress: object = None,
    max_iterations: int | None = None,
    order_variable: str = "i_train_GP",
    targets_variable: str = "y_train_full",
    blind: bool = False,
) -> ScriptRun:
    """Run the script at ``path`` with ``sys.argv = argv`` in ``workdir`` and return what
    it left: per policy (``suffixes``) its sample order and end, and every model.

    A policy's samples are read from ``order_variable`` and the values it learned, per
    cell, from ``targets_variable`` (each with the policy's suffix). For a ``blind``
    script that variable is its whole planned path: the samples are the path's first
    ones, as many as its largest model was trained on, and its planned length is the
    path's.

    ``workdir`` must hold the script's input files; the script writes its trial folder to
    ``workdir/../GPAL/`` (its own choice), which must exist. ``progress``, if given, is
    called with a one-line message at each policy's start and end and every minute.
    ``max_iterations`` caps the script's loop right after the script sets its length
    (:func:`_cap`; short test runs; None runs the script's own length).
    """
    import torch

    say = progress if callable(progress) else (lambda message: None)
    tree = ast.parse(Path(path).read_bytes(), filename=str(path))
    namespace: dict = {"__name__": "__main__", "__file__": str(path), "__builtins__": builtins}
    observer = _Observer(namespace)
    watchdog = _Watchdog(observer, stall_seconds, say)
    ends: dict[str, str] = {}
    cpu: dict[str, float] = dict.fromkeys(suffixes, 0.0)
    wall: dict[str, float] = dict.fromkeys(suffixes, 0.0)
    started_cpu, started_wall = time.process_time(), time.monotonic()
    previous_handler = signal.signal(signal.SIGUSR1, watchdog.interrupt)
    torch.set_num_threads(1)
    watchdog.start()
    try:
        with _script_environment(Path(workdir), argv, plotting), _observed_models(observer):
            seed_everything(seed)
            for node in tree.body:
                policy = statement_policy(node, suffixes)
                if policy is not None and ends.get(policy, "").startswith("error"):
                    continue  # a failed policy stops there, as the script would have
                code = compile(ast.Module(body=[node], type_ignores=[]), str(path), "exec")
                if policy is not None and policy not in ends and observer.policy != policy:
                    say(f"policy {policy}: started")
                if policy is not None:
                    observer.policy = policy
                t_cpu, t_wall = time.process_time(), time.monotonic()
                try:
                    if isinstance(node, ast.For) and policy is not None:
                        watchdog.arm()
                    exec(code, namespace)  # the verified script, unchanged
                except StallError:
                    if policy is None:
                        raise ReferenceRunError(
                            f"{path.name} line {node.lineno}: no progress for {stall_seconds} s "
                            "outside any policy loop"
                        ) from None
                    ends[policy] = "stall"
                    say(f"policy {policy}: stalled (no new model for {stall_seconds} s)")
                except Exception as err:  # the script's own failure, recorded, not hidden
                    started = policy if policy is not None else observer.policy
                    if started is None:
                        raise ReferenceRunError(
                            f"{path.name} line {node.lineno} failed before its first policy: "
                            f"{type(err).__name__}: {err}"
                        ) from err
                    if started not in ends:  # the policy (or its set-up after its first model)
                        ends[started] = f"error: {type(err).__name__}: {err}"
                        say(f"policy {started}: {ends[started]} (line {node.lineno})")
                    else:  # the script's summary after its policies: logged, not read
                        say(f"line {node.lineno}: {type(err).__name__}: {err}")
                finally:
                    watchdog.disarm()
                if max_iterations is not None:
                    _cap(namespace, max_iterations, variable(order_variable, suffixes[0]), blind)
                if policy is not None:
                    cpu[policy] += time.process_time() - t_cpu
                    wall[policy] += time.monotonic() - t_wall
                    if isinstance(node, ast.For):
                        ends.setdefault(policy, "budget")
            observer.flush()
    finally:
        watchdog.done.set()
        signal.signal(signal.SIGUSR1, previous_handler)
    if not observer.grid:
        raise ReferenceRunError(f"{path.name} fitted no model: nothing to read")
    planned = int(namespace.get("sample_iter", 0))
    orders = {s: [int(c) for c in namespace.get(variable(order_variable, s), [])] for s in suffixes}
    if blind:  # the path was planned whole; it was sampled as far as its models reached
        planned = max((len(order) for order in orders.values()), default=0)
        for s in suffixes:
            taken = max((m.n_train for m, _ in observer.models if m.policy == s), default=0)
            orders[s] = orders[s][:taken]
    policies = {
        s: PolicyRun(
            suffix=s,
            order=orders[s],
            targets=np.asarray(namespace.get(variable(targets_variable, s), []), dtype=np.float64),
            script_rmse=[float(v) for v in namespace.get(variable("y_RMS_GP", s), [])],
            end=ends.get(s, "error: the policy never ran"),
            cpu_seconds=cpu[s],
            wall_seconds=wall[s],
        )
        for s in suffixes
    }
    return ScriptRun(
        coords=observer.grid["coords"],
        truth=observer.grid["truth"],
        observed=observer.grid["observed"],
        policies=policies,
        models=[record for record, _ in observer.models],
        planned_samples=planned,
        cpu_seconds=time.process_time() - started_cpu,
        wall_seconds=time.monotonic() - started_wall,
    )


# --- the run record: what a run left, saved so that reading it needs no rerun ----------

#: Version of the run-record layout (:func:`save_run`).
RECORD_VERSION = 1
HYPER_NAMES = ("constant", "noise", "outputscale", "lengthscale1", "lengthscale2")


def save_run(run: ScriptRun, path: Path, about: dict[str, object]) -> None:
    """Write ``run`` (and ``about``: which script, seed and options) to one compressed
    ``.npz`` file, atomically: arrays as arrays, the rest as one JSON string."""
    import json

    from gpal.files import atomic_path

    models = [m for m in run.models if m.mean is not None]
    meta = {
        "version": RECORD_VERSION,
        "about": about,
        "planned_samples": run.planned_samples,
        "cpu_seconds": run.cpu_seconds,
        "wall_seconds": run.wall_seconds,
        "policies": {
            s: {
                "order": p.order,
                "script_rmse": p.script_rmse,
                "end": p.end,
                "cpu_seconds": p.cpu_seconds,
                "wall_seconds": p.wall_seconds,
            }
            for s, p in run.policies.items()
        },
        "model_policy": [m.policy for m in models],
    }
    arrays = {
        "coords": run.coords,
        "truth": run.truth,
        "observed": run.observed,
        "model_n_train": np.array([m.n_train for m in models], dtype=np.int64),
        "model_created": np.array([m.created for m in models], dtype=np.float64),
        "model_mean": np.array([m.mean for m in models], dtype=np.float64).reshape(len(models), -1),
        "model_variance": np.array([m.variance for m in models], dtype=np.float64).reshape(
            len(models), -1
        ),
        "model_hyper": np.array(
            [[m.hyper.get(k, np.nan) for k in HYPER_NAMES] for m in models], dtype=np.float64
        ).reshape(len(models), len(HYPER_NAMES)),
        **{f"targets_{s}": p.targets for s, p in run.policies.items()},
    }
    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, meta=np.array(json.dumps(meta)), **arrays)


def load_run(path: Path) -> tuple[ScriptRun, dict[str, object]]:
    """Read a run record written by :func:`save_run`; its ``about`` beside it."""
    import json

    try:
        with np.load(Path(path), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as err:
        raise ReferenceRunError(f"run record {path} is unreadable ({err}): rerun its job") from None
    meta = json.loads(str(arrays["meta"]))
    if meta.get("version") != RECORD_VERSION:
        raise ReferenceRunError(
            f"run record {path} has layout version {meta.get('version')}, this gpal reads "
            f"{RECORD_VERSION}: rerun its job"
        )
    models = [
        ModelRecord(
            policy=policy,
            n_train=int(n),
            created=float(created),
            mean=mean,
            variance=variance,
            hyper=dict(zip(HYPER_NAMES, map(float, hyper), strict=True)),
        )
        for policy, n, created, mean, variance, hyper in zip(
            meta["model_policy"],
            arrays["model_n_train"],
            arrays["model_created"],
            arrays["model_mean"],
            arrays["model_variance"],
            arrays["model_hyper"],
            strict=True,
        )
    ]
    policies = {
        s: PolicyRun(suffix=s, targets=arrays[f"targets_{s}"], **p)
        for s, p in meta["policies"].items()
    }
    run = ScriptRun(
        coords=arrays["coords"],
        truth=arrays["truth"],
        observed=arrays["observed"],
        policies=policies,
        models=models,
        planned_samples=int(meta["planned_samples"]),
        cpu_seconds=float(meta["cpu_seconds"]),
        wall_seconds=float(meta["wall_seconds"]),
    )
    return run, meta["about"]
