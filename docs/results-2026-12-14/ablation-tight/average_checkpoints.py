"""By hand, not a repo command (session 14): a run directory whose last checkpoint holds the mean of
the actor and critic weights of every checkpoint from iteration START on (the normaliser: the last
checkpoint's). Usage: python average_checkpoints.py RUN OUT START; then skatesim eval --checkpoint
OUT/checkpoints/model_LAST.pt as usual."""
import sys, shutil, torch
from pathlib import Path
src, dst, start = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
cks = sorted((int(p.stem.split('_')[1]), p) for p in (src / 'checkpoints').glob('model_*.pt'))
cks = [p for i, p in cks if i >= start]
(dst / 'checkpoints').mkdir(parents=True, exist_ok=True)
shutil.copy(src / 'config.yaml', dst / 'config.yaml')
ds = [torch.load(p, weights_only=False, map_location='cpu') for p in cks]
out = ds[-1]
for part in ('actor_state_dict', 'critic_state_dict'):
    for k, v in out[part].items():
        if v.is_floating_point() and 'obs_normalizer' not in k:
            out[part][k] = torch.stack([d[part][k] for d in ds]).mean(0)
torch.save(out, dst / 'checkpoints' / cks[-1].name)
print(dst, [p.name for p in cks])
