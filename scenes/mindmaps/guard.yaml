# A town guard: stern, slow to move, no time for jokes (knows no `joke` or `laugh`:
# a guard who sees someone laugh copies the meaning from that character's mind map).
name: guard
description: stern; slow mood, long memory, bristles at insults and theft
stimuli:
  threat: {anger: 0.6, fear: 0.2, surprise: 0.3}
  insult: {anger: 0.8, contempt: 0.4}
  gift: {surprise: 0.4, contempt: 0.3, happiness: 0.2}
  theft: {anger: 0.9, surprise: 0.2}
  explosion: {surprise: 0.9, fear: 0.5}
  scream: {surprise: 0.6, anger: 0.3}
actions:
  chuckle: {label: happiness, emotion: happiness, weight: 0.3}
  smirk: {label: contempt, emotion: contempt, weight: 0.3}
  glower: {label: anger, emotion: anger, weight: 0.4}
  bark: {label: anger, emotion: anger, weight: 0.7}
  startle: {label: surprise, emotion: surprise, weight: 0.5, then: glower}
  brace: {label: fear, emotion: fear, weight: 0.4}
  sigh: {label: sadness, emotion: sadness, weight: 0.3}
representative:
  anger: glower
  contempt: smirk
mood: {alpha: 0.5, beta: 0.3, lambda: 0.2}
decay: {duration: 8s, curve: quadratic, hint_interval: 3s}
fuzziness: 0.0
