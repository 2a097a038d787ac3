# Does adding real frames of neighbouring blocks in the last stage help frames it never
# saw? (issue 18: a proxy, fixed before the run, for retraining the last stage on all 100
# dev frames, which cannot be scored on val_blocks.) configs/lmo_lite0_n_direct_long_qat.yaml
# with val_blocks' blocks 1, 3 and 5 (configs/splits/val_blocks_135.txt, 30 frames) added to
# the 50 train_blocks frames, real weight 0.5 kept and shared by frame count (0.3125 +
# 0.1875), same init, epochs and seed; only the data differs.
# Scored once, INT8 (--int8 --calib TRAIN_BLOCKS_DIR --calib-count 50), --pose fused
# --max-per-class 1, on the held-out blocks 2 and 4 (configs/splits/val_blocks_24.txt, 20
# frames), against the shipped INT8 file (the same stage without them) on the same frames.
# Decision rule, fixed before either was scored there: if this run's ADD(-S) is not below
# the shipped file's, configs/lmo_lite0_n_direct_long_qat_dev100.yaml (all 100 dev frames)
# is run and its pair replaces the shipped files unscored (the card gives the val_blocks
# figure of the recipe without val, 21.1); otherwise the shipped files stay.
# Run: bislim6d train configs/ablation/lmo_lite0_n_direct_long_qat_plus_val135.yaml --no-val
#   --out runs/train/lmo_lite0_n_direct_long_qat_plus_val135
name: lmo_lite0_n_direct_long_qat_plus_val135
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../../data_synth/lmo_table, weight: 0.5}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../../../shared/data/lmo/splits/train_blocks.txt, weight: 0.3125}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../splits/val_blocks_135.txt, weight: 0.1875}
  val: {root: ../../../shared/data/lmo, split: test, split_file: ../splits/val_blocks_24.txt}
  occluders: ../../../shared/data/backgrounds
  min_visib: 0.1
augment:
  rotation_deg: 15
  tilt_deg: 8
  scale: [0.75, 1.35]
  shift: 0.15
loss:
  kind: ploss
schedule:
  epochs: 6
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0001
  freeze_blocks: 6
  warmup_epochs: 0.5
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
  quantization_aware: true
out: runs/train
init: ../../runs/train/lmo_lite0_n_direct_long/last.pt
direct_pose: true
