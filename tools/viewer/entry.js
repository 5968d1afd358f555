// The parts of three.js the viewer page uses (src/forcerig/viewer/viewer.js), bundled by
// esbuild into one minified script that sets the global FORCERIG_THREE.
export {
  AnimationMixer, Box3, BufferAttribute, BufferGeometry, Color, DirectionalLight, DoubleSide,
  HemisphereLight, InstancedMesh, LineBasicMaterial, LineSegments, MathUtils, Matrix4,
  MeshBasicMaterial, MeshLambertMaterial, PerspectiveCamera, Quaternion, REVISION, Scene,
  SphereGeometry, SRGBColorSpace, Vector3, WebGLRenderer,
} from 'three';
export { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
