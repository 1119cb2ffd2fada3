# zoo entry lstm3_small_bones: the single source of truth for its hyperparameters.
name: lstm3_small_bones
base: lstm3_small   # the paper's recipe at CPU size; only the loss differs
description: >-
  lstm3_small with a bone-length term in the training loss: the MSE plus, at weight 1.0, the squared change of every link's length against the target frame's (de-normalised positions, in units of the position spread), so outputs that keep the skeleton's bones weigh less in the gradient.
reference: >-
  Khan, Huttunen, Suominen, Gotchev (2017), Recurrent Neural Networks for Modeling Motion Capture Data, section 2.2 (units reduced) and section 4 (future work: "semantically-rooted regularization" that lets outputs honouring inter-joint relations weigh less in the gradient); the term is motionzoo.bones.BoneLengthLoss (issue 19 section 6)
# the same weight as training.bone_loss (motionzoo.models.losses); validation loss stays the MSE
loss:
  mse: 1.0
  bone_length: 1.0
