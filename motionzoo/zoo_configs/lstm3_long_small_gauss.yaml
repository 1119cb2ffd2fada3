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
