# The shipped recon.yaml with one change (keys not named here keep the shipped values: the code's
# defaults equal config/recon.yaml, tests/test_cold_restarts.py): a cold fit from the mean code
# beside the warm one whenever the touch count has doubled, the lower loss kept.
cold_restarts: true
