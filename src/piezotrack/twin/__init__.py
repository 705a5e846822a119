"""The digital twin of a closed-loop piezoelectric actuator."""

from piezotrack.twin.config import PlantConfig, load_config
from piezotrack.twin.plant import TwinPlant

__all__ = ["PlantConfig", "TwinPlant", "load_config"]
