# Candidate LM-O model (issue 18): BiSlim-6D nano neck and heads on an ImageNet-pretrained
# EfficientNet-Lite0 backbone (stem and first 6 blocks frozen), for the 8 Occluded-LINEMOD
# objects. The recipe was fixed before the run was scored: 32 epochs (what fitted the
# session's CPU time), no validation while training; the last epoch is the candidate,
# scored once on val_blocks afterwards (models/README.md). Its ablation pair with a
# CSPDarknet from scratch: configs/ablation/lmo_scratch_table.yaml.
# Data: 2400 table-top renders (bislim6d synth ../shared/data/lmo/models
# ../data_synth/lmo_table --n 2400 --seed 0 --camera ../shared/data/lmo/camera.json
# --backgrounds ../shared/data/backgrounds --scene tabletop) and the 50 real LM-O
# train_blocks images; val_blocks (whole blocks of the sequence apart from the training
# ones) is never trained on.
# Scored once (benchmarks/results/accuracy_levers.md): 14.2% 2D / 5.1% ADD(-S) fp32 on
# val_blocks after 75 CPU minutes; not shipped (the shipped file: 33.0 / 19.1 on unseen
# frames).
name: lmo_lite0_n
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
