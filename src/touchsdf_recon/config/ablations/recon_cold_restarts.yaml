# Cold restarts alone, as measured before they shipped (keys not named here keep the shipped
# values, tests/test_cold_restarts.py): a cold fit from the mean code beside the warm one
# whenever the touch count has doubled, the lower loss kept, and no training-code starts (the
# shipped recon.yaml adds 3).
cold_restarts: true
training_code_starts: 0
