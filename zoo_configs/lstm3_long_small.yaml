# zoo entry lstm3_long_small: the single source of truth for its hyperparameters.
# The CPU recipe for long-horizon generation; each part says which paper it comes from.
name: lstm3_long_small
base: lstm3_small   # the stack at 256 units; the gates, initialisers, data and training below
description: >-
  CPU-sized LSTM3 that keeps moving for thousands of frames: facing-normalised joint positions with root velocity and turning at 30 fps, a next-frame target at every step, trained with auto-conditioning (its own predictions fed back) and left/right mirroring.
reference: >-
  Khan et al. (2017) for the stacked LSTM3 and its next-frame task; Holden, Saito, Komura (2016) and Holden, Komura, Saito (2017, PFNN) for the local representation; Zhou et al. (2018, acLSTM) for auto-conditioning (acLSTM uses 5 real / 5 own frames; here 5 / 10) and 30 fps; Fragkiadaki et al. (2015) and Martinez et al. (2017) for a target at every step; QuaterNet (Pavllo et al. 2018) for mirroring
architecture:
  recurrent_activation: sigmoid   # standard LSTM gates (acLSTM, Martinez et al.)
  kernel_initializer: glorot_uniform
  recurrent_initializer: orthogonal
  unit_forget_bias: true
  output_mode: sequence   # a target at every step
optimizer: {class_name: Adam, config: {learning_rate: 0.001, clipnorm: 1.0}}
data:
  window: 60
  step: 5
  batch_size: 64         # the feedback unroll is overhead-bound: 64 sequences cost 1.5x 32
  targets: sequence
  representation: local   # Holden et al. 2016 / PFNN 2017
  fps: 30                 # acLSTM's rate
  augment: [mirror]
training:
  scheme: auto_conditioning   # acLSTM; own blocks twice acLSTM's 5 (measured: 5/5 slowed to 0.66x the data's motion by frame 400)
  ground_truth_frames: 5
  condition_frames: 10
  # the epoch kept is the one whose free-running validation motion is closest to the data's
  # (MotionQuality's val_retention_gap); teacher-forced val_loss kept falling while generated
  # motion swung between 0.5x and 0.85x the data's from one epoch to the next
  monitor: val_retention_gap
  # a bone-length term (motionzoo.bones.BoneLengthLoss): the coordinate-wise MSE alone lets the
  # error grow along the chain (forearms 3.7-4.5 cm off as shipped before; 0.7 with it, docs/results.md)
  bone_loss: 1.0
generation:
  # Measured on Bandai-Namco: projecting each fed-back frame onto the bone lengths lowered motion
  # retention to ~0.45 (the model learnt from its own unprojected outputs); unprojected, bone
  # error stays under 1 cm. Turn it on for models trained by teacher forcing.
  constrain_bones: false
