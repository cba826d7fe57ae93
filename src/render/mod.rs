//! The renderer: a Whitted ray tracer on the kernel's span lists.
//!
//! A scene ([`scene::Scene`]) holds solids, a camera, lights, materials and
//! textures. [`trace::Tracer`] finds each ray's nearest surface crossing
//! from the solids' spans (so a ray that starts inside a solid knows it),
//! shades it with ambient, Lambert and Phong terms, and traces only the
//! shadow, reflection and refraction rays the scene calls for
//! ([`trace::Effects`]). [`film`] writes the images.

pub mod camera;
pub mod film;
pub mod job;
pub mod scene;
pub mod texture;
pub mod trace;
