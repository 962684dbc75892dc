# A child: every stimulus lands hard (high beta) and fades fast.
name: child
description: impressionable; big reactions that fade in seconds
stimuli:
  gift: {happiness: 1.0, surprise: 0.8}
  joke: {happiness: 0.9}
  laugh: {happiness: 0.7}
  compliment: {happiness: 0.6}
  insult: {sadness: 0.9, anger: 0.3}
  scold: {sadness: 0.7, fear: 0.3}
  threat: {fear: 1.0, sadness: 0.3}
  explosion: {fear: 0.9, surprise: 0.9}
  bad_smell: {disgust: 1.0}
actions:
  giggle: {label: happiness, emotion: happiness, weight: 0.35}
  squeal: {label: happiness, emotion: happiness, weight: 0.7}
  wow: {label: surprise, emotion: surprise, weight: 0.4, then: giggle}
  pout: {label: sadness, emotion: sadness, weight: 0.3}
  cry: {label: sadness, emotion: sadness, weight: 0.6}
  hide: {label: fear, emotion: fear, weight: 0.45, then: cry}
  yuck: {label: disgust, emotion: disgust, weight: 0.4}
  stomp: {label: anger, emotion: anger, weight: 0.4, then: pout}
representative:
  happiness: giggle
  sadness: pout
  fear: hide
mood: {alpha: 0.7, beta: 0.8, lambda: 0.3}
decay: {duration: 3s, curve: sigmoid, hint_interval: 1s}
fuzziness: 0.1
