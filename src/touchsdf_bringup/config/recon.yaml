# recon_node parameters of the live session and of replay.
/**:
  ros__parameters:
    config: ""                # empty: share/touchsdf_recon/config/recon.yaml (fit + meshing)
    model_dir: ""             # empty: share/touchsdf_recon/models/deepsdf_cpu
    frame_id: world
    publish_marker: true
    suggest_touches: true     # rank the next touches after every fit (suggest_touch service)
    suggestions: 64           # candidates kept per fit, best first (sim_node considers 64)
    ground_truth_roots: [""]  # folders besides the touchsdf cache whose meshes ObjectInfo.mesh_uri
                              # may name as ground truth ([""]: the cache only; others refused)
