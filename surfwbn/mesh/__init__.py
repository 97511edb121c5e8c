"""Triangle meshes: the Surface, its refinement, closest points and sharp feature lines."""
