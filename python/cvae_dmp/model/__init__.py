"""The CVAE over DMP forces: training, generation, fine-tune (via-points, obstacles), save and
load."""

from cvae_dmp.model.augment import augment
from cvae_dmp.model.config import ModelConfig
from cvae_dmp.model.cvae_dmp import CVAEDMP, FinetuneResult, Trajectories
from cvae_dmp.model.finetune import Box
from cvae_dmp.model.io import ModelFileError

__all__ = [
    "CVAEDMP",
    "Box",
    "FinetuneResult",
    "ModelConfig",
    "ModelFileError",
    "Trajectories",
    "augment",
]
