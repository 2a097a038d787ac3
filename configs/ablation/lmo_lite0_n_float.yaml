# Issue 18's render lever, the row accuracy_levers.md lacked: configs/lmo_lite0_n.yaml (32
# epochs, pretrained Lite0, 2400 renders at weight 0.5 + the 50 train_blocks frames at 0.5)
# with the renders made the old way, objects floating in front of the background photos
# (--scene float), instead of resting on a textured table among distractors. Same seed,
# count, camera and photos:
#   bislim6d synth ../shared/data/lmo/models ../data_synth/lmo_float --n 2400 --seed 0
#     --camera ../shared/data/lmo/camera.json --backgrounds ../shared/data/backgrounds
#     --scene float
# Fixed before it runs: no validation while training; the last epoch exported (fp32) and
# scored once on val_blocks with accuracy_levers.md's command, next to the table-top row
# (14.2% 2D / 5.1% ADD(-S), 2026-12-17, on an older CPU and code whose losses agree to
# rounding). An ablation row only: nothing ships from it. Its table-top twin runs beside it
# on the same machine, with the same code, so that the pair is at an equal budget there:
#   bislim6d train configs/lmo_lite0_n.yaml --no-val --out runs/train/lmo_lite0_n_rerun_zen5
# scored the same way (it also shows how far a rerun of one config moves the scores).
# Run: bislim6d train configs/ablation/lmo_lite0_n_float.yaml --no-val
#   --out runs/train/lmo_lite0_n_float
name: lmo_lite0_n_float
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../../data_synth/lmo_float, weight: 0.5}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../../../shared/data/lmo/splits/train_blocks.txt, weight: 0.5}
  val: {root: ../../../shared/data/lmo, split: test, split_file: ../../../shared/data/lmo/splits/val_blocks.txt}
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
  epochs: 32
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.001
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
