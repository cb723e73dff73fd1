// node validate_gltf.js FILE.glb: the Khronos glTF validator's report (JSON) on stdout; exit 1 on errors.
const fs = require("fs");
const validator = require("gltf-validator");
const data = new Uint8Array(fs.readFileSync(process.argv[2]));
validator.validateBytes(data, {maxIssues: 50}).then(report => {
  console.log(JSON.stringify(report.issues, null, 1));
  process.exit(report.issues.numErrors > 0 ? 1 : 0);
}, err => { console.error(String(err)); process.exit(2); });
