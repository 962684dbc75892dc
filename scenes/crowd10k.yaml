# The benchmark scene: a square of 10,000 villagers, 1 m apart, seeing 1.6 m around.
# `crowdface bench` (tick_ms_*) resizes the crowd to 1k / 10k / 100k at this density.
name: crowd10k
seed: 11
tick_rate: 30
duration: 10s
database: {spec: builtin, compression: 0.9}
mindmaps:
  villager: {include: mindmaps/villager.yaml}
perception: {radius: 1.6, refractory: 3s, max_hops: 2}
idle: {hop_interval: 1.5s, hold: 600ms}
face: {hold: 800ms, variants: 4, max_clips_per_tick: 64}
contexts:
  - weights: {happiness: 0.1}
crowds:
  - name: villagers
    count: 10000
    mindmap: villager
    layout: grid
    center: [0, 0]
    size: [99, 99]
    personality:
      happiness: [0.1, 0.5]
      surprise: [0.0, 0.2]
      anger: [0.0, 0.15]
      fear: [0.0, 0.1]
events:
  - {at: 1s, stimulus: gift, to: {center: [0, 0], radius: 3}}
  - {at: 3s, world: explosion, center: [20, 20], radius: 6, weights: {fear: 1.0, surprise: 0.3}}
  - {at: 5s, stimulus: joke, to: villagers}
