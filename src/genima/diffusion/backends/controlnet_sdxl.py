"""``sdxl-turbo``: the ``sd-turbo`` recipe on SDXL-Turbo (paper §4 "SDXL improves performance over SD").

The same ControlNet-from-UNet training; SDXL adds its extra conditioning: the pooled embedding of the second
text encoder and the size/crop "time ids" (original size, crop top-left, target size; here all the image
size and no crop), built by the pipeline's own ``_get_add_time_ids`` so training matches inference.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from diffusers import StableDiffusionXLControlNetPipeline, StableDiffusionXLPipeline

from genima.diffusion.backends.controlnet_sd import ControlNetSDBackend


class ControlNetSDXLBackend(ControlNetSDBackend):
    name = "sdxl-turbo"
    base_pipeline_cls = StableDiffusionXLPipeline
    controlnet_pipeline_cls = StableDiffusionXLControlNetPipeline

    @classmethod
    def controlnet_pipeline(cls, base: Any, controlnet: Any) -> Any:
        return cls.controlnet_pipeline_cls.from_pipe(base, controlnet=controlnet, add_watermarker=False)

    def added_cond_kwargs(self, prompts: Sequence[str], embeds: tuple[torch.Tensor, ...], size: tuple[int, int]
                          ) -> dict[str, Any]:
        pooled = embeds[1]
        time_ids = self.pipe._get_add_time_ids(size, (0, 0), size, dtype=pooled.dtype,
                                               text_encoder_projection_dim=self.pipe.text_encoder_2.config.projection_dim)
        return {"text_embeds": pooled, "time_ids": time_ids.to(pooled.device).repeat(len(prompts), 1)}
