"""digital-eye: foveated face search (Butko & Movellan, "Infomax Control of Eye Movements")."""

__version__ = "0.1.0"
