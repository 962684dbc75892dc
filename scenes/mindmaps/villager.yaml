# A friendly villager: pleased by little, startled by threats, slow to anger.
# Shared by scenes with `include: mindmaps/villager.yaml` (relative to the scene).
name: villager
description: friendly local; smiles at gifts and jokes, cowers at threats
stimuli:
  gift: {happiness: 0.7, surprise: 0.9}
  compliment: {happiness: 0.6}
  joke: {happiness: 0.8, surprise: 0.2}
  insult: {anger: 0.6, sadness: 0.4, contempt: 0.2}
  threat: {fear: 0.8, surprise: 0.5, anger: 0.1}
  scream: {fear: 0.6, surprise: 0.7}
  explosion: {fear: 0.9, surprise: 1.0}
  bad_smell: {disgust: 0.8, contempt: 0.1}
actions:
  smile: {label: happiness, emotion: happiness, weight: 0.3}
  grin: {label: happiness, emotion: happiness, weight: 0.45}
  laugh: {label: happiness, emotion: happiness, weight: 0.6}
  gasp: {label: surprise, emotion: surprise, weight: 0.35, then: smile}
  startle: {label: surprise, emotion: surprise, weight: 0.6, then: cower}
  cower: {label: fear, emotion: fear, weight: 0.4}
  frown: {label: anger, emotion: anger, weight: 0.3}
  scowl: {label: anger, emotion: anger, weight: 0.5}
  sulk: {label: sadness, emotion: sadness, weight: 0.35}
  wince: {label: disgust, emotion: disgust, weight: 0.35}
  sneer: {label: contempt, emotion: contempt, weight: 0.3}
representative:
  happiness: smile
  sadness: sulk
  anger: frown
  fear: cower
mood: {alpha: 0.6, beta: 0.5, lambda: 0.3, form: blend}
decay: {duration: 6s, curve: sigmoid, hint_interval: 2s}
fuzziness: 0.05
