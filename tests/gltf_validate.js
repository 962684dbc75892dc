// Validate a .glb with the Khronos glTF validator (npm gltf-validator); prints the report JSON.
// Usage: node tests/gltf_validate.js FILE.glb  (NODE_PATH must reach gltf-validator)
const fs = require("fs");
const validator = require("gltf-validator");
const data = new Uint8Array(fs.readFileSync(process.argv[2]));
validator
  .validateBytes(data, { maxIssues: 100 })
  .then((report) => console.log(JSON.stringify(report)))
  .catch((err) => { console.error(String(err)); process.exit(3); });
