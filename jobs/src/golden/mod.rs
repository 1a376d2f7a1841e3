//! Golden-image regression: cases (`case`), frames read back (`image`), the comparison of
//! frames (`compare`, with the perceptual metric in `flip`) and of per-frame metrics
//! (`metrics`), checking and blessing cases (`check`), and the reports CI and people read
//! (`report`: `report.json`, `junit`: `junit.xml`, `html`: `index.html`).

pub mod bless;
pub mod case;
pub mod check;
pub mod compare;
pub mod flip;
pub mod html;
pub mod image;
pub mod junit;
pub mod metrics;
pub mod pictures;
pub mod report;
