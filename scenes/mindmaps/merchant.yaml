# A market merchant: warm to customers, fierce about theft, scornful of hagglers.
name: merchant
description: warm to buyers and laughter, furious at theft, scornful of haggling
stimuli:
  gift: {happiness: 0.9, surprise: 0.3}
  compliment: {happiness: 0.5}
  joke: {happiness: 0.5}
  laugh: {happiness: 0.4}
  haggle: {contempt: 0.5, anger: 0.2}
  insult: {anger: 0.5, contempt: 0.6}
  theft: {anger: 0.9, surprise: 0.5}
  threat: {fear: 0.6, anger: 0.3}
  explosion: {fear: 0.8, surprise: 0.9}
actions:
  chuckle: {label: happiness, emotion: happiness, weight: 0.3}
  beam: {label: happiness, emotion: happiness, weight: 0.55}
  eyebrows_up: {label: surprise, emotion: surprise, weight: 0.4, then: glare}
  glare: {label: anger, emotion: anger, weight: 0.4}
  shout: {label: anger, emotion: anger, weight: 0.7}
  scoff: {label: contempt, emotion: contempt, weight: 0.35}
  flinch: {label: fear, emotion: fear, weight: 0.4}
  grimace: {label: disgust, emotion: disgust, weight: 0.4}
representative:
  happiness: chuckle
  contempt: scoff
  anger: glare
mood: {alpha: 0.5, beta: 0.6, lambda: 0.4}
decay: {duration: 4s, curve: linear, hint_interval: 1500ms}
fuzziness: 0.05
