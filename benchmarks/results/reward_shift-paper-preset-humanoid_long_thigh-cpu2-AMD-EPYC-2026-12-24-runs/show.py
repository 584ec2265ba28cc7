import json, sys
keys = ('train/env_steps', 'train/episode_length', 'disc/learner_f', 'disc/expert_f', 'train/reward', 'disc/reward_shift', 'eval/return')
for path in sys.argv[1:]:
    print('==', path)
    print(' '.join(k.split('/')[1] for k in keys))
    for line in open(path):
        r = json.loads(line)
        print(' '.join(str(round(r[k], 2)) if k in r else '-' for k in keys))
