"""The ``genima`` command line: ``genima <command> [--config FILE] [key=value ...]``.

Each command reads one section of the root config (:mod:`genima.sections`); overrides are relative to it.
Handlers are imported lazily so ``genima --help`` stays fast. Bad input exits non-zero with one line naming
the file, key or episode (set ``GENIMA_DEBUG=1`` for the traceback).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass

from genima import __version__
from genima.config import ConfigError
from genima.sections import load_config, sections_like
from genima.signals import Terminated, install_signal_handlers


@dataclass(frozen=True)
class Command:
    words: tuple[str, ...]  # e.g. ("train", "controller")
    section: str | None  # config section; None for commands that take a path instead
    target: str  # "module:function"
    help: str


COMMANDS: tuple[Command, ...] = (
    Command(("collect",), "collect", "genima.sim.collect:run", "scripted-expert demonstrations into an episode store"),
    Command(("sim", "preview"), "sim_preview", "genima.sim.preview:run", "PNG of the four camera views of a task"),
    Command(("render",), "render", "genima.targets.stage:run", "target spheres: diffusion pairs, controller samples"),
    Command(("render", "preview"), "render_preview", "genima.targets.preview:run",
            "PNG grid of observation, targets and a random-background sample"),
    Command(("train", "diffusion"), "train_diffusion", "genima.diffusion.train:run",
            "train the diffusion agent (draws target spheres)"),
    Command(("draw",), "draw", "genima.diffusion.drawings:run",
            "the controller's training samples with a trained diffusion model's own drawings"),
    Command(("train", "controller"), "train_controller", "genima.control.train:run",
            "train the controller (ACT / Diffusion Policy)"),
    Command(("eval",), "eval", "genima.evaluate.rollout:run", "closed-loop evaluation of an agent in simulation"),
    Command(("eval", "targets"), "eval_targets", "genima.diffusion.eval_targets:run",
            "accuracy of drawn target spheres on held-out frames"),
    Command(("eval", "actions"), "eval_actions", "genima.control.eval_actions:run",
            "open-loop accuracy of a controller's action chunks on held-out episodes"),
    Command(("report",), "report", "genima.report.page:run", "Markdown/HTML report of evaluation results"),
    *(Command(("ablations", what), "ablations", f"genima.ablations:run_{what}", help)
      for what, help in (("list", "the paper's Fig. 4 ablations and their overrides"),
                         ("run", "check the ablations, then run one DVC experiment each, resumably"),
                         ("queue", "check the ablations, then queue one DVC experiment each"),
                         ("collect", "fetch finished ablation experiments' evaluations for the report"))),
    Command(("serve",), "serve", "genima.serve.server:run",
            "a trained agent behind a WebSocket policy server (127.0.0.1 unless host= says otherwise)"),
    Command(("repro",), "repro", "genima.repro:run",
            "a DVC pipeline's out-of-date stages, jobs at a time, recorded as one named experiment"),
    Command(("quickstart",), "quickstart", "genima.quickstart:run", "the tiny pipeline end to end, to a report"),
    *(Command(("bench", what), "bench", f"genima.bench.{what}:run", f"benchmark: {what}")
      for what in ("store", "sim", "render", "controller", "diffusion", "pixel", "checkpoint", "eval", "serve")),
    Command(("bench", "gpu"), "bench", "genima.bench.gpu:run",
            "the prepared GPU check of the paper profile (pipelines/gpu_check.sh): one JSON"),
    Command(("data", "validate"), None, "genima.data.inspect:validate_command", "check a dataset; non-zero if bad"),
    Command(("data", "info"), None, "genima.data.inspect:info_command", "per-task counts, steps, cameras, size"),
    Command(("rig", "check"), None, "genima.rig.calibration:check_command",
            "check a rig's calibration file and show its cameras"),
    Command(("rig", "from-sim"), "rig_from_sim", "genima.rig.sim:run",
            "a calibration file and a real-like recording from simulated demos"),
    Command(("export", "lerobot"), "export_lerobot", "genima.lerobot.export:run",
            "an episode store as a LeRobotDataset v3 (lossless PNG frames) for LeRobot's policies and tools"),
    Command(("import", "lerobot"), "import_lerobot", "genima.lerobot.importer:run",
            "a LeRobotDataset v3 into an episode store (a genima export exactly, others as a recording)"),
    Command(("checkpoint", "convert"), None, "genima.control.convert:convert_command",
            "rewrite an older genima's pickled checkpoints safely (unpickles them once: only files you trust)"),
)


def _load(target: str) -> Callable:
    module, _, func = target.partition(":")
    return getattr(importlib.import_module(module), func)


def _find(words: list[str]) -> tuple[Command | None, list[str]]:
    """The longest command matching the leading words, and the remaining arguments."""
    best: Command | None = None
    for cmd in COMMANDS:
        n = len(cmd.words)
        if tuple(words[:n]) == cmd.words and (best is None or n > len(best.words)):
            best = cmd
    return best, words[len(best.words):] if best else words


def _leaf_parser(cmd: Command) -> argparse.ArgumentParser:
    prog = "genima " + " ".join(cmd.words)
    if cmd.section is None:
        p = argparse.ArgumentParser(prog=prog, description=cmd.help, allow_abbrev=False)
        p.add_argument("path", help="dataset folder or file (data, rig), checkpoint file or training out_dir")
        return p
    from genima.config import annotated_yaml

    try:
        defaults = annotated_yaml(load_config(cmd.section))
    except Exception as exc:  # pragma: no cover - defaults always load
        defaults = f"(could not load defaults: {exc})"
    p = argparse.ArgumentParser(
        prog=prog, description=cmd.help, formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,  # `--sec=x` must not silently mean --section
        epilog=f"config section '{cmd.section}': each key's default, then its help and allowed values.\n"
               f"Override a key with key=value or --key=value (nested keys a.b=value, lists key=[a,b]).\n\n"
               + defaults,
    )
    p.add_argument("--config", action="append", default=[], metavar="FILE",
                   help="profile YAML (e.g. configs/paper.yaml, params.yaml); may repeat, merged in order")
    p.add_argument("--on-stale", choices=("error", "replace"), default=None,
                   help="outputs left by a run with other settings: refuse (default) or delete and redo "
                        "(what dvc.yaml uses); also GENIMA_ON_STALE")
    p.add_argument("--section", default=cmd.section, metavar="NAME",
                   help=f"read another section of the same kind (default: {cmd.section}), e.g. collect_val")
    p.add_argument("overrides", nargs="*", metavar="key=value",
                   help="config overrides, e.g. sim.image_size=64 (or --sim.image_size=64); listed below")
    return p


_DASHED_OVERRIDE = re.compile(r"--([A-Za-z_][\w.]*)=(.*)", re.DOTALL)


def parse_args(parser: argparse.ArgumentParser, args: list[str]) -> argparse.Namespace:
    """Parse a command's arguments, taking ``--key=value`` for the override ``key=value`` (the spelling most
    command lines use) and answering any other unknown option with one line saying how keys are set.

    Intermixed parsing keeps overrides on either side of an option (``a=1 --config F b=2``) in their order."""
    _, unknown = parser.parse_known_intermixed_args(args)
    dashed = {a for a in unknown if _DASHED_OVERRIDE.fullmatch(a)}
    other = [a for a in unknown if a.startswith("-") and a not in dashed]  # overrides after one come back too
    if other:
        key = other[0].lstrip("-").partition("=")[0] or "KEY"
        parser.exit(2, f"{parser.prog}: error: unknown option '{other[0]}'; config keys are set as {key}=VALUE "
                       f"(or --{key}=VALUE); `{parser.prog} --help` lists them\n")
    return parser.parse_intermixed_args([a[2:] if a in dashed else a for a in args])


def _top_help() -> str:
    lines = [f"genima {__version__}: Generative Image as Action Models", "",
             "usage: genima <command> [--config FILE] [key=value ...]", "", "commands:"]
    for cmd in COMMANDS:
        lines.append(f"  {' '.join(cmd.words):<22} {cmd.help}")
    lines += ["  config show <command>  print the resolved config of a command", "",
              "`genima <command> --help` lists every key of that command with its default."]
    return "\n".join(lines)


def _group_help(word: str) -> str:
    subs = [c for c in COMMANDS if c.words[0] == word]
    lines = [f"usage: genima {word} <subcommand> ...", "", "subcommands:"]
    lines += [f"  {' '.join(c.words):<22} {c.help}" for c in subs]
    return "\n".join(lines)


def _config_show(args: list[str]) -> int:
    from genima.config import resolved_yaml

    cmd, rest = _find(args)
    if cmd is None or cmd.section is None or not args or args[0] in ("-h", "--help"):
        print("usage: genima config show <command> [--config FILE] [key=value ...]")
        return 0 if args and args[0] in ("-h", "--help") else 2
    ns = parse_args(_leaf_parser(cmd), rest)
    print(resolved_yaml(load_config(_section(cmd, ns.section), ns.config, ns.overrides)), end="")
    return 0


def _section(cmd: Command, requested: str) -> str:
    assert cmd.section is not None
    allowed = sections_like(cmd.section)
    if requested not in allowed:
        raise ConfigError(f"--section {requested}: not a section for 'genima {' '.join(cmd.words)}'; "
                          f"valid: {allowed}")
    return requested


def dispatch(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_top_help())
        return 0 if argv else 2
    if argv[0] in ("-V", "--version"):
        print(__version__)
        return 0
    if argv[:2] == ["config", "show"]:
        return _config_show(argv[2:])
    cmd, rest = _find(argv)
    if cmd is None:
        groups = {c.words[0] for c in COMMANDS if len(c.words) > 1}
        if argv[0] in groups:
            print(_group_help(argv[0]))
            return 0 if argv[1:2] in (["-h"], ["--help"]) else 2
        print(f"genima: unknown command '{argv[0]}'\n\n{_top_help()}", file=sys.stderr)
        return 2
    parser = _leaf_parser(cmd)
    ns = parser.parse_args(rest) if cmd.section is None else parse_args(parser, rest)
    if getattr(ns, "on_stale", None):
        from genima.identity import ON_STALE_ENV

        os.environ[ON_STALE_ENV] = ns.on_stale
    handler = _load(cmd.target)
    if cmd.section is None:
        return int(handler(ns.path) or 0)
    return int(handler(load_config(_section(cmd, ns.section), ns.config, ns.overrides)) or 0)


def main(argv: list[str] | None = None) -> int:
    from genima.errors import GenimaError
    from genima.log import filter_library_noise

    if argv is None:  # the console command (not a caller embedding genima): signals stop it cleanly
        install_signal_handlers()
    argv = sys.argv[1:] if argv is None else argv
    filter_library_noise()
    try:
        code = dispatch(argv)
    except (GenimaError, FileNotFoundError) as exc:
        if os.environ.get("GENIMA_DEBUG"):
            raise
        print(f"genima: error: {exc}", file=sys.stderr)
        code = getattr(exc, "exit_code", 1)
    except OSError as exc:  # a full disk, a read-only or unwritable out_dir, a file where a folder should be
        if os.environ.get("GENIMA_DEBUG"):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"genima: error: {where}{exc.strerror or exc}", file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        print("genima: interrupted; rerun the same command to resume", file=sys.stderr)
        code = 130
    except Terminated as exc:
        print(f"genima: stopped by signal {exc.signum}; rerun the same command to resume", file=sys.stderr)
        code = int(exc.code)
    return code


if __name__ == "__main__":
    sys.exit(main())
