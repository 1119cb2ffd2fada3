# zoo entry lstm3_long_small_gauss: the single source of truth for its hyperparameters.
# lstm3_long_small with a stochastic head: more than one continuation per seed (issue 19 section 2).
name: lstm3_long_small_gauss
base: lstm3_long_small   # the stack, data, auto-conditioning and bone term; only the head differs
description: >-
  lstm3_long_small with a per-frame diagonal Gaussian head (a learned log-variance per value): trained by negative log-likelihood, generate(..., sample=True, temperature=t, random_state=s) draws a different take from the same seed.
reference: >-
  Graves (2013), "Generating Sequences With Recurrent Neural Networks", for likelihood-trained output distributions of an RNN and temperature-scaled sampling; Fragkiadaki et al. (2015, ERD) for a Gaussian (mixture) output on motion capture; lstm3_long_small for the rest
architecture:
  output_head: gaussian   # the mean is today's frame; the variance is learned per value
generation:
  # sample=True draws at this temperature unless told. On the 26 test takes (7.5-minute run,
  # kept epoch 15, benchmarks/time_to_quality.py --temperature): 0.2 keeps every 100-frame block
  # at 1.04x the data's motion or closer (0.3: 1.25, 0.5: 1.73 with 1.2 cm bone error: jitter),
  # and 10,000 frames at 0.99-1.09 per 1000
  temperature: 0.2
