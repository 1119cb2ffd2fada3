# zoo entry lstm3_long_small_cond: the single source of truth for its hyperparameters.
# lstm3_long_small asked for a content and a style (issue 19): labels and a stochastic head.
name: lstm3_long_small_cond
base: lstm3_long_small   # the stack, data, auto-conditioning and bone term
description: >-
  lstm3_long_small with a per-frame Gaussian head (generate(..., sample=True) draws), conditioned on Bandai-Namco's content (walk, run, bow, ...) and style (old, proud, ...): a learned 16-value embedding per field beside every frame, so generate(model, seed, n, labels={"content": "run", "style": "old"}) asks for a motion, a label schedule changes it mid-take, and seed=None starts from the training data's neutral pose of the labels.
reference: >-
  Guo et al. (2020, Action2Motion) and Petrovich et al. (2021, ACTOR) for action-conditioned motion generation and its evaluation; Lee et al. (2023, MultiAct) for label sequences with one recurrent generator; Khan et al. (2017) future work ("more control over the motion categories generated"); lstm3_long_small for the rest
architecture:
  label_embedding: 16
  output_head: gaussian   # more than one take per seed and labels: generate(..., sample=True)
data:
  labels: bandai   # content + style from the file names (motionzoo.data.labels preset)
  # half the training windows go over into another take, labels switching there: without it
  # every window holds one take, its past frames tell the motion and the labels are ignored
  # (asked for another content, 0.17 content accuracy after 11 epochs); MultiAct trains on
  # transitions too
  augment: [mirror, transition]
training:
  # the epoch kept: the lowest validation NLL. lstm3_long_small's val_retention_gap kept epoch 14
  # of 30 here, whose labels were followed less (asked for another content: 0.52 content accuracy
  # against 0.64 at epoch 30, benchmarks/control.py on the test takes). In the 30-minute run of
  # the preset (49 epochs) the lowest NLL, epoch 44, also follows labels best on the validation
  # takes (content accuracy asked for each of 10 contents: 0.69; epoch 49: 0.67; epoch 30: 0.62)
  monitor: val_loss
generation:
  # sample=True draws at this temperature unless told. Sampled motion per 100-frame block against
  # the data's depends on the takes' content mix: on the 26 test takes 0.84-0.94 at 0.5 (0.4:
  # 0.68-0.75, 1.0: 1.7-1.9, jitter), on the 20 validation takes 1.36-1.41 (0.4: 1.24-1.28);
  # benchmarks/control.py
  temperature: 0.5
