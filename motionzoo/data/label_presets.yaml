# Built-in label presets, read by motionzoo/data/labels.py (TakeLabels.from_preset, labels="NAME").
#
# A preset is a regular expression searched in each file's name (not its folder): its named groups
# are the label fields. Each field's vocabulary is fixed here, sorted, so that a label's id does not
# depend on which files a dataset reads (a split by file can leave a one-take content out of
# training, and a model trained on one part must read the other with the same ids). ``mirror``
# names the labels a left/right mirror of a take swaps (one direction; it holds both ways).

presets:
  bandai:
    description: >-
      Bandai-Namco-Research-Motiondataset-1: dataset-1_<content>_<style>_<take>.bvh, 16 contents in
      up to 15 styles (174 takes). The dance-long take is stored outside git at the pinned commit
      and is not in the vocabulary.
    pattern: '^dataset-1_(?P<content>[^_]+)_(?P<style>[^_]+)_[0-9]+\.bvh$'
    vocabularies:
      content: [bow, bye, byebye, call, dance-short, dash, guide, kick, punch, respond, run, slash,
                walk, walk-back, walk-left, walk-right]
      style: [active, angry, childish, chimpira, feminine, giant, happy, masculinity, musical,
              normal, not-confident, old, proud, sad, tired]
    mirror:   # a left/right mirror swaps these labels (TakeLabels.mirror_ids)
      content: {walk-left: walk-right}

  bandai_2:
    description: >-
      Bandai-Namco-Research-Motiondataset-2: dataset-2_<content>_<style>_<take>.bvh, 10 contents
      in 7 styles (2,902 takes; the vocabularies come from the packaged manifest's file names).
    pattern: '^dataset-2_(?P<content>[^_]+)_(?P<style>[^_]+)_[0-9]+\.bvh$'
    vocabularies:
      content: [raise-up-both-hands, raise-up-left-hand, raise-up-right-hand, run, walk,
                walk-turn-left, walk-turn-right, wave-both-hands, wave-left-hand, wave-right-hand]
      style: [active, elderly, exhausted, feminine, masculine, normal, youthful]
    mirror:
      content: {raise-up-left-hand: raise-up-right-hand, walk-turn-left: walk-turn-right,
                wave-left-hand: wave-right-hand}
