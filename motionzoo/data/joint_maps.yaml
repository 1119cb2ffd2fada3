# Built-in joint-name maps, read by motionzoo/data/joint_map.py.
#
# Every map renames a naming family's joints onto one canonical set: the Mixamo / MotionBuilder
# (HumanIK) names without the "mixamorig:" prefix, plus the few extra joints other families have.
# Fixed points, so that mixed corpora keep every limb under joints="shared":
#   Hips     the pelvis (the joint that carries the root motion under Bandai-Namco's static Root)
#   Spine2   the chest joint the shoulders (clavicles) hang from; Spine1 the spine joint below it
#   Neck     the joint the head hangs from; Head the head
#   {Left,Right}Shoulder / Arm / ForeArm / Hand        clavicle, upper arm, elbow, wrist
#   {Left,Right}UpLeg / Leg / Foot / ToeBase           hip joint, knee, ankle, toe
# Joints a map does not name keep their names.
#
# A family has one or more variants. A variant applies to a file when one of its `detect` names is
# among the file's joints (after `strip_prefix`, a regular expression cut from the start of each
# name). `joint_map="NAME"` tries the variants of one family; `joint_map="auto"` tries every
# variant of every family in the order below and keeps the first that applies, per file.

canonical: [Root, Hips, LowerBack, Spine, Spine1, Spine2, LowerNeck, Neck, Neck1, Head, HeadTop_End,
            LeftEye, RightEye,
            LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftFingerBase,
            LeftHandThumb1, LeftHandThumb2, LeftHandThumb3, LeftHandIndex1, LeftHandIndex2,
            LeftHandIndex3, LeftHandMiddle1, LeftHandMiddle2, LeftHandMiddle3, LeftHandRing1,
            LeftHandRing2, LeftHandRing3, LeftHandPinky1, LeftHandPinky2, LeftHandPinky3,
            RightShoulder, RightArm, RightForeArm, RightHand, RightFingerBase,
            RightHandThumb1, RightHandThumb2, RightHandThumb3, RightHandIndex1, RightHandIndex2,
            RightHandIndex3, RightHandMiddle1, RightHandMiddle2, RightHandMiddle3, RightHandRing1,
            RightHandRing2, RightHandRing3, RightHandPinky1, RightHandPinky2, RightHandPinky3,
            LeftHipJoint, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, LeftToe_End,
            RightHipJoint, RightUpLeg, RightLeg, RightFoot, RightToeBase, RightToe_End]

families:
  mixamo:
    - variant: mixamo
      detect_prefix: true   # applies when a joint name starts with the prefix
      strip_prefix: "mixamorig[0-9]*[:_]"
      names: {}

  bandai_namco:   # Bandai-Namco-Research-Motiondataset 1 and 2
    - variant: bandai_namco
      detect: [joint_Root, UpperArm_L, UpperArm_R, UpperLeg_L, UpperLeg_R]
      names:
        joint_Root: Root
        Spine: Spine1
        Chest: Spine2
        Shoulder_L: LeftShoulder
        UpperArm_L: LeftArm
        LowerArm_L: LeftForeArm
        Hand_L: LeftHand
        Shoulder_R: RightShoulder
        UpperArm_R: RightArm
        LowerArm_R: RightForeArm
        Hand_R: RightHand
        UpperLeg_L: LeftUpLeg
        LowerLeg_L: LeftLeg
        Foot_L: LeftFoot
        Toes_L: LeftToeBase
        UpperLeg_R: RightUpLeg
        LowerLeg_R: RightLeg
        Foot_R: RightFoot
        Toes_R: RightToeBase

  cmu:
    # 3ds-Max / biped-style names (cmu_bvh11, the cgspeed conversion; also mocapbank's 19 joints):
    # LeftShoulder is the upper arm there, LeftCollar the clavicle
    - variant: cmu_biped
      detect: [LeftCollar, RightCollar, LeftHip, RightHip, LeftKnee, RightKnee, lowerback, lowerneck]
      names:
        LHipJoint: LeftHipJoint
        LeftHip: LeftUpLeg
        LeftKnee: LeftLeg
        LeftAnkle: LeftFoot
        LeftToe: LeftToeBase
        RHipJoint: RightHipJoint
        RightHip: RightUpLeg
        RightKnee: RightLeg
        RightAnkle: RightFoot
        RightToe: RightToeBase
        lowerback: LowerBack
        Chest: Spine1
        Chest2: Spine2
        lowerneck: LowerNeck
        LeftCollar: LeftShoulder
        LeftShoulder: LeftArm
        LeftElbow: LeftForeArm
        LeftWrist: LeftHand
        lhand: LeftFingerBase
        LFingers: LeftHandIndex1
        LThumb: LeftHandThumb1
        RightCollar: RightShoulder
        RightShoulder: RightArm
        RightElbow: RightForeArm
        RightWrist: RightHand
        rhand: RightFingerBase
        RFingers: RightHandIndex1
        RThumb: RightHandThumb1
    # MotionBuilder-style names (cmu_fairmotion, xia_deep_motion_editing): LowerBack sits on the
    # hips and Neck on the chest (both zero length); Neck1 is the neck the head hangs from
    - variant: cmu_motionbuilder
      detect: [LHipJoint, RHipJoint, LowerBack, Neck1, LeftFingerBase, RightFingerBase]
      names:
        LHipJoint: LeftHipJoint
        RHipJoint: RightHipJoint
        Spine: Spine1
        Spine1: Spine2
        Neck: LowerNeck
        Neck1: Neck
        LFingers: LeftHandIndex1
        LThumb: LeftHandThumb1
        RFingers: RightHandIndex1
        RThumb: RightHandThumb1

  lafan1:   # Ubisoft LAFAN1 (and rigs retargeted to it)
    - variant: lafan1
      detect: [LeftToe, RightToe]
      names:
        LeftToe: LeftToeBase
        RightToe: RightToeBase

  unreal:
    # Unreal Engine's mannequins (and tools that export onto them): a static root above the
    # pelvis, twist and IK bones beside the limbs (they keep their names). UE5's Manny and Quinn
    # have five spine joints (the clavicles hang from spine_05) and two neck joints
    - variant: unreal5
      detect: [spine_05, neck_02]
      names:
        root: Root
        pelvis: Hips
        spine_01: Spine
        spine_04: Spine1
        spine_05: Spine2
        neck_01: LowerNeck
        neck_02: Neck
        head: Head
        clavicle_l: LeftShoulder
        upperarm_l: LeftArm
        lowerarm_l: LeftForeArm
        hand_l: LeftHand
        thigh_l: LeftUpLeg
        calf_l: LeftLeg
        foot_l: LeftFoot
        ball_l: LeftToeBase
        thumb_01_l: LeftHandThumb1
        thumb_02_l: LeftHandThumb2
        thumb_03_l: LeftHandThumb3
        index_01_l: LeftHandIndex1
        index_02_l: LeftHandIndex2
        index_03_l: LeftHandIndex3
        middle_01_l: LeftHandMiddle1
        middle_02_l: LeftHandMiddle2
        middle_03_l: LeftHandMiddle3
        ring_01_l: LeftHandRing1
        ring_02_l: LeftHandRing2
        ring_03_l: LeftHandRing3
        pinky_01_l: LeftHandPinky1
        pinky_02_l: LeftHandPinky2
        pinky_03_l: LeftHandPinky3
        clavicle_r: RightShoulder
        upperarm_r: RightArm
        lowerarm_r: RightForeArm
        hand_r: RightHand
        thigh_r: RightUpLeg
        calf_r: RightLeg
        foot_r: RightFoot
        ball_r: RightToeBase
        thumb_01_r: RightHandThumb1
        thumb_02_r: RightHandThumb2
        thumb_03_r: RightHandThumb3
        index_01_r: RightHandIndex1
        index_02_r: RightHandIndex2
        index_03_r: RightHandIndex3
        middle_01_r: RightHandMiddle1
        middle_02_r: RightHandMiddle2
        middle_03_r: RightHandMiddle3
        ring_01_r: RightHandRing1
        ring_02_r: RightHandRing2
        ring_03_r: RightHandRing3
        pinky_01_r: RightHandPinky1
        pinky_02_r: RightHandPinky2
        pinky_03_r: RightHandPinky3
    # UE4's SK_Mannequin: three spine joints (the clavicles hang from spine_03), one neck joint
    - variant: unreal4
      detect: [thigh_l, thigh_r, upperarm_l, upperarm_r]
      names:
        root: Root
        pelvis: Hips
        spine_01: Spine
        spine_02: Spine1
        spine_03: Spine2
        neck_01: Neck
        head: Head
        clavicle_l: LeftShoulder
        upperarm_l: LeftArm
        lowerarm_l: LeftForeArm
        hand_l: LeftHand
        thigh_l: LeftUpLeg
        calf_l: LeftLeg
        foot_l: LeftFoot
        ball_l: LeftToeBase
        thumb_01_l: LeftHandThumb1
        thumb_02_l: LeftHandThumb2
        thumb_03_l: LeftHandThumb3
        index_01_l: LeftHandIndex1
        index_02_l: LeftHandIndex2
        index_03_l: LeftHandIndex3
        middle_01_l: LeftHandMiddle1
        middle_02_l: LeftHandMiddle2
        middle_03_l: LeftHandMiddle3
        ring_01_l: LeftHandRing1
        ring_02_l: LeftHandRing2
        ring_03_l: LeftHandRing3
        pinky_01_l: LeftHandPinky1
        pinky_02_l: LeftHandPinky2
        pinky_03_l: LeftHandPinky3
        clavicle_r: RightShoulder
        upperarm_r: RightArm
        lowerarm_r: RightForeArm
        hand_r: RightHand
        thigh_r: RightUpLeg
        calf_r: RightLeg
        foot_r: RightFoot
        ball_r: RightToeBase
        thumb_01_r: RightHandThumb1
        thumb_02_r: RightHandThumb2
        thumb_03_r: RightHandThumb3
        index_01_r: RightHandIndex1
        index_02_r: RightHandIndex2
        index_03_r: RightHandIndex3
        middle_01_r: RightHandMiddle1
        middle_02_r: RightHandMiddle2
        middle_03_r: RightHandMiddle3
        ring_01_r: RightHandRing1
        ring_02_r: RightHandRing2
        ring_03_r: RightHandRing3
        pinky_01_r: RightHandPinky1
        pinky_02_r: RightHandPinky2
        pinky_03_r: RightHandPinky3
