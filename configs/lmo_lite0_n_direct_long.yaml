# Longer direct-pose training (issues 18 and 19): configs/lmo_lite0_n_direct.yaml
# continued, because that run's depth loss was still falling (its median depth error,
# 4.5%, is 2-4x what ADD(-S) at 0.1 d allows). Starts from that run's last checkpoint (EMA
# weights), a new warm-up + cosine schedule of 50 epochs at lr 3e-4 (the first run: 30 at
# 5e-4), everything else equal. Fixed before the run was scored: no validation while
# training, the last epoch exported and scored once on val_blocks with --pose pnp, direct
# and fused (benchmarks/results/direct_pose.md); also its INT8 file, and fp32 + INT8
# exports at a 384x512 input (--input-size 384x512, for speed), each with --pose fused.
# The init file is made by the commands in configs/lmo_lite0_n_direct.yaml, then
# bislim6d train configs/lmo_lite0_n_direct.yaml --no-val --out runs/train/lmo_lite0_n_direct
# Scored once (2026-12-18): fused 97.6 / 27.3 / 21.7 / 6.7 (recall / 2D / ADD(-S) / 5cm5deg),
# median depth error 3.8%; INT8 17.5; 384x512 fp32 17.9, INT8 17.1; after 133.3 more CPU
# minutes (epochs 15-49 resumed with --set schedule.threads=2). Not shipped (speed).
name: lmo_lite0_n_direct_long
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
  epochs: 50
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0003
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
init: ../runs/train/lmo_lite0_n_direct/last.pt
direct_pose: true
