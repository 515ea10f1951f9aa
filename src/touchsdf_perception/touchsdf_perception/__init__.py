"""TouchSDF perception core: tactile image -> local surface patch (touch chart CNN, baselines)."""

from touchsdf_msgs_py.threads import apply_cpu_defaults

apply_cpu_defaults()  # before anything here imports torch (see touchsdf_msgs_py/threads.py)
