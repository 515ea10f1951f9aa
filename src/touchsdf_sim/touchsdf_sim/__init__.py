"""touchsdf_sim."""
