# The QAT run at a 384x512 network input (issue 18's speed floor): the Lite0 graph at
# 480x640 runs at 37-39 FPS end to end here, and a 384x512 export of the same weights is
# about 1.4x faster but loses 4 points ADD(-S) (configs/lmo_lite0_n_direct_long.yaml's
# 384x512 scores: fp32 17.9, INT8 17.1 against 21.7). This fine-tune teaches the network
# that scale: configs/lmo_lite0_n_direct_long_qat.yaml's last checkpoint (EMA weights)
# trained 8 more epochs on 384x512 letterboxed images (the 640x480 frames at 0.8; the
# 320x320 training windows cost what they did at 480x640), INT8 rounding simulated as
# before, a warm-up of half an epoch and a cosine from lr 2e-4, everything else equal.
# Chosen without a val_blocks score: the candidate for val_blocks is picked on the
# selection sets only (benchmarks/results/input_size_selection.md).
# The init file is made by the commands in configs/lmo_lite0_n_direct_long_qat.yaml, then
# bislim6d train configs/lmo_lite0_n_direct_long_qat.yaml --no-val --out runs/train/lmo_lite0_n_direct_long_qat
name: lmo_lite0_n_direct_qat_384
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [384, 512]      # (H, W): 640x480 images at scale 0.8
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../data_synth/lmo_table, weight: 0.5}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/train_blocks.txt, weight: 0.5}
  val: {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/val_blocks.txt}
  occluders: ../../shared/data/backgrounds
  min_visib: 0.1
augment:
  rotation_deg: 15
  tilt_deg: 8
  scale: [0.75, 1.35]
  shift: 0.15
loss:
  kind: ploss
schedule:
  epochs: 8
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0002
  freeze_blocks: 6
  warmup_epochs: 0.5
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
  quantization_aware: true
out: runs/train
init: ../runs/train/lmo_lite0_n_direct_long_qat/last.pt
direct_pose: true
