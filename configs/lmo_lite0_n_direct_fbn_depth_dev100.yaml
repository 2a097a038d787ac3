# The dev100 twin of configs/lmo_lite0_n_direct_fbn_depth.yaml (the rule in
# configs/lmo_lite0_n_direct_fbn_depth_seed1.yaml decides whether it ships; not scored on
# val_blocks, which it trains on): the same 20 epochs with fixed BatchNorms and
# loss.l_depth 6 from the shipped fp32 file (models/bislim6d_lmo_lite0_dev100.onnx, as of
# 2026-12-24) on the table-top renders 0.5, train_blocks 0.25 and val_blocks 0.25, 1 thread,
# then configs/lmo_lite0_n_direct_fbn_depth_qat_dev100.yaml.
# Run: bislim6d train configs/lmo_lite0_n_direct_fbn_depth_dev100.yaml --no-val --out runs/train/lmo_lite0_n_direct_fbn_depth_dev100
# Init (renamed 2026-12-25, when these runs replaced the shipped files): the shipped fp32
# file as it was until then, `mkdir -p runs/init && git show
# 9623c1b:models/bislim6d_lmo_lite0_dev100.onnx > runs/init/bislim6d_lmo_lite0_dev100_9623c1b.onnx`
# (the runs read it from models/, where it stood then).
name: lmo_lite0_n_direct_fbn_depth_dev100
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../data_synth/lmo_table, weight: 0.5}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/train_blocks.txt, weight: 0.25}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/val_blocks.txt, weight: 0.25}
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
  l_depth: 6.0
schedule:
  epochs: 20
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0001
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
  fixed_batchnorm: true
out: runs/train
init: ../runs/init/bislim6d_lmo_lite0_dev100_9623c1b.onnx
direct_pose: true
