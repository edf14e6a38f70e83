# paper.yaml with measurement dropout: each sample (all 8 points at once) is lost with
# probability 0.5; the filter then only propagates (P+ = P + W).
faults:
  measurement_dropout_probability: 0.5
  seed: 0
mpc:
  keep_out_between_samples: 4              # K: r_min at 4 sub-samples per dt too, as in every scenario but paper.yaml
