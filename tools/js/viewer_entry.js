// What the model pages need of three.js (tools/js/package.json bundles this into one script).
export { AmbientLight, AnimationMixer, Box3, Clock, Color, DirectionalLight, PerspectiveCamera, Scene, SRGBColorSpace,
         Vector3, WebGLRenderer } from "three";
export { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
export { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
