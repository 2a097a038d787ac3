# Smoke run: trains on the committed example scene (examples/lmo_synth, 4 rendered LM-O
# images) in seconds, so that every network can be trained, exported and run end to end
# without a dataset download:
#   bislim6d train configs/smoke.yaml --set network=NAME --max-steps 2 --out DIR
#   torchrun --nproc_per_node 2 $(which bislim6d) train configs/smoke.yaml --max-steps 4 --out DIR
# The weights it makes detect nothing; it checks that the pipeline fits together.
name: smoke
network: bislim
size: n
input_size: [192, 256]      # (H, W): the 640x480 examples letterboxed at scale 0.4
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../examples/lmo_synth, split: test}
schedule:
  epochs: 2
  epoch_size: 8
  batch_size: 2
  warmup_epochs: 0.5
  workers: 0
  threads: 1
out: runs/train
