# The default scene (`crowdface demo`): a market plaza at midday.
# Named characters stand in a row at the top (y = 4); the townsfolk crowd fills the
# square below. Positions in metres, x right, y up; times as 2s, 500ms or ticks.
name: plaza
seed: 7
tick_rate: 30
duration: 20s

database:
  spec: builtin          # any DB SPEC: builtin, builtin:ckplus, ckplus:PATH, npz:PATH ...
  compression: 0.9       # or sample_threshold / merge_threshold

mindmaps:                # inline, or `include:` files relative to this scene
  villager: {include: mindmaps/villager.yaml}
  merchant: {include: mindmaps/merchant.yaml}
  guard: {include: mindmaps/guard.yaml}
  child: {include: mindmaps/child.yaml}
  gossip:                # the only one who knows `rumour` and `whisper`
    description: knows everything first and cannot keep it
    stimuli:
      news: {surprise: 0.9, happiness: 0.3}
      rumour: {surprise: 0.7, fear: 0.3}
      gift: {happiness: 0.6}
      explosion: {fear: 0.9, surprise: 0.8}
    actions:
      whisper: {label: surprise, emotion: surprise, weight: 0.55}
      smirk: {label: contempt, emotion: contempt, weight: 0.3}
      titter: {label: happiness, emotion: happiness, weight: 0.4}
      shriek: {label: fear, emotion: fear, weight: 0.5}
    mood: {alpha: 0.6, beta: 0.6}
    decay: {duration: 5s, curve: sigmoid}

perception: {radius: 1.6, refractory: 3s, max_hops: 2}
idle: {hop_interval: 1.2s, hold: 500ms}
face: {hold: 1s, variants: 4}
view: {depth: 0.35}           # faces at the back row drawn 35 % smaller (people in a square)

contexts:
  - name: midday
    weights: {happiness: 0.1}
  - name: market stalls        # near the merchant the mood is brighter
    circle: {center: [-6, 4], radius: 3}
    weights: {happiness: 0.3}

world_stimuli:                 # events of the world: they land with these weights on
  explosion: {fear: 1.0, surprise: 0.3}   # everyone they reach, whatever a mind map says

characters:
  - name: alice                # the merchant
    position: [-6, 4]
    mindmap: merchant
    personality: {happiness: 0.5, contempt: 0.1}
    affection: {bob: {happiness: 0.6}}
  - name: bob                  # a cheerful villager, fond of alice
    position: [-3, 4]
    mindmap: villager
    personality: {happiness: 0.4, surprise: 0.1}
    mood: {happiness: 0.3}
    affection:
      alice: {happiness: 0.9}
      carl: {anger: 0.7, fear: 0.3}
  - name: carl                 # the guard, who has no time for anyone
    position: [0, 4]
    mindmap: guard
    personality: {anger: 0.25, contempt: 0.2}
  - name: dora                 # a child
    position: [3, 4]
    mindmap: child
    personality: {happiness: 0.5}
  - name: gus                  # the gossip, at the front of the crowd; loud
    position: [0, 0.4]
    mindmap: gossip
    personality: {surprise: 0.3, contempt: 0.2}
    perception_radius: 2.6     # who perceives gus's actions (default: perception.radius)

crowds:
  - name: townsfolk
    count: 200
    mindmap: villager
    layout: scatter            # grid | random | ring | scatter | clusters | rows
    center: [0, -5]
    size: [19, 9]              # width, height (ring: radius instead)
    personality:               # a value, or a range drawn per member with the seed
      happiness: [0.1, 0.4]
      surprise: [0.0, 0.2]
      sadness: [0.0, 0.2]
      anger: [0.0, 0.15]
    affection: {carl: {fear: 0.3}}

events:
  - {at: 1s, stimulus: gift, from: alice, to: bob}
  - {at: 3s, stimulus: gift, from: bob, to: dora}
  - {at: 4s, stimulus: insult, from: carl, to: [bob, dora]}
  - {at: 4500ms, stimulus: insult, from: carl, to: bob}     # twice: bob's smile turns
  - {at: 6s, stimulus: news, to: gus}           # gus whispers; neighbours copy `whisper`
  - {at: 9s, stimulus: rumour, from: gus, to: {center: [0, -3], radius: 4}}
  - {at: 11s, stimulus: theft, to: [alice, carl]}   # no source: both must know it
  - at: 13s                                     # a world stimulus: no source
    world: explosion
    center: [8, -8]
    radius: 4
  - {at: 16s, stimulus: joke, to: townsfolk}
