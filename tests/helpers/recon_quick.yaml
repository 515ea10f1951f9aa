# recon core settings (a partial recon YAML: the shipped config/recon.yaml plus what it names)
# for integration tests of behaviour other than what the shipped fit reconstructs: fault
# tolerance, the session store and recon_node's interface. A short fit and coarse live meshes
# keep such a test to a few minutes on a CPU without bf16 units, where a shipped live fit takes
# 10-50 s. The tests of the shipped settings' results (test_graph_end_to_end,
# test_placement_graph, test_active_touch_graph, test_touches_improve_the_fit) and of stopping
# a node mid-fit (test_shutdown) run the shipped recon.yaml.
training_code_starts: 0          # no batched training-code starts at a cold start
cold_restarts: false             # no restart from the mean code when the touch count doubles
latent_fit:
  max_iterations: 60             # cold start (shipped: up to 1000, early stop)
  max_iterations_warm: 20        # warm start (shipped: up to 100)
live_meshing:
  resolution: 64                 # shipped: 128
  coarse_resolution: 16
