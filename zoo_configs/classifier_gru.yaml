# zoo entry classifier_gru: the motion classifier of the recognition metrics (issue 19 section 3).
# Not a generator: it reads windows and predicts each label field (motionzoo.models.classifier).
name: classifier_gru
builder: classifier_gru
description: >-
  Motion classifier for the Action2Motion/ACTOR recognition metrics: two stacked GRUs over 2-second windows of facing-normalised joint positions (30 fps), whose last state goes through a 30-unit tanh layer (the features FID, diversity and multimodality are measured in) to one softmax head per label field (content and style for the Bandai-Namco labels).
reference: >-
  Guo et al. (2020), Action2Motion, section 4.2: a GRU motion classifier trained on real data (2 GRU layers of 128 units, a 30-unit tanh feature layer) for recognition accuracy, FID, diversity and multimodality; Petrovich et al. (2021, ACTOR) for the same protocol; Holden, Saito, Komura (2016) for the local representation
architecture:
  layers: 2
  units: 128
  feature_units: 30
  feature_activation: tanh
  recurrent_activation: sigmoid
  dropout: 0.0
  input_noise: 0.1       # std of Gaussian noise on the normalised inputs while training
optimizer: {class_name: Adam, config: {learning_rate: 0.001, clipnorm: 1.0}}
loss: sparse_categorical_crossentropy   # one per label field
data:
  window: 60
  step: 10
  batch_size: 64
  representation: local   # Holden et al. 2016, as lstm3_long_small
  fps: 30
  # no augment: the sequence's mirror turns walk-left into walk-right (a content label) and
  # keeps the label; label_mirror mirrors half the training windows with the labels swapped
  # (the labels' mirror: TakeLabels.mirror_ids)
  label_mirror: true
  labels: bandai          # the label fields and vocabularies; fit_classifier passes the data's
