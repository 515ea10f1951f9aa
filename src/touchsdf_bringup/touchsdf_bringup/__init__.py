"""touchsdf_bringup."""
