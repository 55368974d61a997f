"""The options that load and run an agent, one home for ``genima eval`` and ``genima serve``."""

from __future__ import annotations

from dataclasses import dataclass

from genima.config import choice, value


@dataclass
class AgentOptions:
    """Where an agent's models come from and how they run; :class:`~genima.evaluate.config.EvalConfig` and
    :class:`~genima.serve.config.ServeConfig` extend it (each with its own ``agent`` choice), so the keys mean
    the same in both and are read by :func:`genima.agents.agent_factory`."""

    diffusion_checkpoint: str = "outputs/checkpoints/diffusion"
    controller_checkpoint: str = "outputs/checkpoints/controller"
    device: str = choice("cpu", "cpu", "cuda", "auto", help="auto: cuda when a GPU is present")
    precision: str = choice("fp32", "fp32", "bf16", "auto",
                            help="inference precision of the diffusion agent and the controller; auto: bf16 on a "
                                 "GPU that supports it, else fp32 (bf16 is slow on CPUs without AMX)")
    diffusion_steps: int = value(0, ge=0, help="sampling steps of the diffusion agent; 0 = the checkpoint's default")
    diffusion_compile: bool = value(False, help="channels_last + torch.compile of the diffusion agent's denoiser: "
                                    "faster drawings after a start-up of 15-40 s per process on a CPU, which pays "
                                    "off after ~1,500 drawings (a long-running server, not an evaluation worker; "
                                    "docs/benchmarks.md 'pixel'); off: the checkpoint's diffusion.compile")
    temporal_ensemble: bool = value(False, help="ACT's temporal ensembling: query every step and execute the "
                                    "weighted average of every chunk's action for it (paper appendix: off)")
    ensemble_m: float = value(0.01, ge=0.0, help="temporal ensembling weight w_i = exp(-m * i) (ACT)")
    trust_checkpoint: bool = value(False, help="also read an older genima's pickled checkpoints (unpickling can run "
                                             "code: only files you trust; `genima checkpoint convert` rewrites them)")
