"""Files: reading surfaces, samples and images, writing samples and meshes, all or nothing."""
