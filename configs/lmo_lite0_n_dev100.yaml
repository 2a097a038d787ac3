# The chosen LM-O recipe retrained on all 100 dev images (issue 18 allows it for the
# shipped file): configs/lmo_lite0_n.yaml with the 50 val_blocks frames added to the 50
# train_blocks frames (the real data keeps its weight 0.5), everything else equal. It is
# the first stage of the chain whose val_blocks figures, trained without val_blocks, are
# in benchmarks/results/direct_pose.md (fused 21.7 ADD(-S)): this config for 32 epochs,
# resumed with --set schedule.epochs=56 --resume, then the stages of
# configs/lmo_lite0_n_direct.yaml and configs/lmo_lite0_n_direct_long.yaml with the same
# data change. It cannot be scored on val_blocks (it trains on them); only the frames
# nobody here has can score it.
name: lmo_lite0_n_dev100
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
