# The chosen LM-O recipe made cheaper at inference (issue 18's 40 FPS floor): the long
# direct-pose run (configs/lmo_lite0_n_direct_long.yaml) fine-tuned at the input it will
# run at, 384x512 (640x480 frames at scale 0.8; training windows stay 320x320, so a step
# costs what it did at 640). Its own 384x512 export, trained at 640, lost 3.8 ADD(-S)
# points (21.7 -> 17.9 fused). Starts from that run's last checkpoint (EMA weights), a new
# warm-up + cosine schedule of 20 epochs at lr 2e-4, everything else equal.
# Fixed before the run was scored: no validation while training, the last epoch exported
# at 384x512 in fp32 and INT8 (--int8 --calib TRAIN_BLOCKS_DIR --calib-count 50) and each
# scored once on val_blocks with --pose fused --max-per-class 1, each also once with
# --refine region (issue 20); nothing else is scored. Decision rule, fixed before the
# scores: the pair replaces the shipped files if the INT8 file scores above 19.1 ADD(-S)
# without refinement (the shipped file's figure on unseen frames); INT8 is then the
# default precision (speed), the fp32 file ships beside it.
# The init file is made by the commands in configs/lmo_lite0_n_direct_long.yaml.
# Scored once (2026-12-18), recall / 2D / ADD(-S) / 5cm5deg: fp32 95.3 / 25.2 / 17.1 / 6.6,
# INT8 94.0 / 23.1 / 14.3 / 5.3; with --refine region fp32 27.6, INT8 23.2 ADD(-S). 53.1
# CPU min (--set schedule.threads=2). Not shipped: 14.3 is not above 19.1.
name: lmo_lite0_n_direct_384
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
  epochs: 20
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0002
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
init: ../runs/train/lmo_lite0_n_direct_long/last.pt
direct_pose: true
